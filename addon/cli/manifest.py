"""The batch's record of a finished file: ``FILE.blend.shading-models.json`` beside the .blend.

Written by the per-file command (``one_file``) when a batch asks for it (the variable
:data:`RUN_VARIABLE` holds the batch's run id), after the command and its save succeeded,
so it is there exactly when the file is done. It holds the command line, the objects
worked on, and the size and modification time of the .blend and of every output as they
were when the command finished. Read without Blender by the batch parent:

- ``--skip-done`` (:func:`is_done`): a file whose manifest has the same command and
  options, and whose .blend and outputs are still as recorded (none changed or missing
  since), is skipped, so a half-finished library bake can be restarted.
- a farm task that is retried after its worker died (:func:`done_in_run`): the manifest
  of the same run says the killed attempt finished (its save completed), so the file is
  not baked a second time.

Written atomically (beside, then renamed), so a reader sees the old record or the new one.
No bpy here.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable

RUN_VARIABLE = "SHADING_MODELS_BATCH_RUN"  # set by the batch in each worker's environment
SUFFIX = ".shading-models.json"
VERSION = 1


def path_for(blend: str) -> str:
    """``a/b.blend`` → ``a/b.blend.shading-models.json`` (a link's record sits beside the link)."""
    return os.path.abspath(blend) + SUFFIX


def _stamp(path: str) -> list[int] | None:
    """[size, mtime in ns] of a file, None when it is not there."""
    try:
        status = os.stat(path)
    except OSError:
        return None
    return [status.st_size, status.st_mtime_ns]


def write(blend: str, run: str, argv: list[str], objects: Iterable[str], outputs: Iterable[str]) -> str:
    """Record that ``argv`` finished on ``blend`` in batch run ``run``; the manifest's path."""
    record = {
        "version": VERSION,
        "run": run,
        "argv": list(argv),
        "objects": list(objects),
        "blend": _stamp(blend),
        "outputs": {os.path.abspath(p): _stamp(p) for p in outputs},
    }
    target = path_for(blend)
    beside = f"{target}.tmp-{os.getpid()}"
    with open(beside, "w", encoding="utf-8") as stream:
        json.dump(record, stream, indent=1)
    os.replace(beside, target)
    return target


def read(blend: str) -> dict | None:
    """The file's record, or None (none, unreadable, or of another version)."""
    try:
        with open(path_for(blend), encoding="utf-8") as stream:
            record = json.load(stream)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("version") == VERSION else None


def is_done(blend: str, argv: list[str]) -> bool:
    """Whether ``argv`` has finished on ``blend`` and nothing changed since: same command and
    options, the .blend and every output as recorded (an edited or re-saved .blend, or a
    deleted or rewritten output, makes the file run again)."""
    record = read(blend)
    if record is None or record.get("argv") != list(argv):
        return False
    if record.get("blend") is None or _stamp(blend) != record["blend"]:
        return False
    return all(stamp is not None and _stamp(path) == stamp for path, stamp in record.get("outputs", {}).items())


def done_in_run(blend: str, run: str) -> dict | None:
    """The record when batch run ``run`` itself already finished ``blend``, else None."""
    record = read(blend)
    return record if record is not None and record.get("run") == run else None
