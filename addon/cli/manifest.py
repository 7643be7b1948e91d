"""The batch's record of finished commands: ``FILE.blend.shading-models.json`` beside the .blend.

Written by the per-file command (``one_file``) when a batch asks for it (the variable
:data:`RUN_VARIABLE` holds the batch's run id), after the command and its save succeeded,
while the command holds the file (``lock``). It keeps one record per command line (so
``normals`` then ``bake`` keeps both), each with the objects worked on and the content
(size and SHA-256) of what the command read and wrote: the .blend before and after it,
the files the .blend reads (textures, linked libraries) and every output; and the history
of the .blend's content from record to record, which a record replaced by a later run of
its command line would otherwise take with it. Clocks play no
part, so a machine whose clock differs from the storage's, a same-size edit, or a file
replaced under its old modification time cannot fool it. Read without Blender by the
batch parent:

- ``--skip-done`` (:func:`why_not_done`): a command whose record has the same command
  line, whose inputs and outputs are as recorded, and whose .blend is as it left it (or as
  later recorded commands left it: ``normals --save`` then ``bake --save``), is skipped.
- a retried farm task (:func:`find` with the run): the record of the same run says an
  earlier attempt finished the file (its save completed), so it is not baked again.

Written atomically (beside, then renamed), so a reader sees the old manifest or the new
one. A manifest that is not one (another version, another shape) counts as none. No bpy.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterable

RUN_VARIABLE = "SHADING_MODELS_BATCH_RUN"  # set by the batch in each worker's environment
SKIP_VARIABLE = "SHADING_MODELS_SKIP_DONE"  # set by batch --skip-done: the worker looks again once it holds the file
SUFFIX = ".shading-models.json"
VERSION = 2

Digest = list  # [size in bytes, SHA-256 in hex]


def path_for(blend: str) -> str:
    """``a/b.blend`` → ``a/b.blend.shading-models.json`` (a link's record sits beside the link)."""
    return os.path.abspath(blend) + SUFFIX


def digest(path: str) -> Digest | None:
    """[size, SHA-256] of a file's content, None when it cannot be read."""
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            return [size, hashlib.file_digest(stream, "sha256").hexdigest()]
    except OSError:
        return None


def _is_digest(value) -> bool:
    return (isinstance(value, list) and len(value) == 2 and isinstance(value[0], int)
            and isinstance(value[1], str))


def _is_files(value) -> bool:
    return isinstance(value, dict) and all(isinstance(k, str) and (v is None or _is_digest(v)) for k, v in value.items())


def _is_record(record) -> bool:
    """A record this version wrote: anything else (hand-edited, truncated, another shape) is none."""
    return (isinstance(record, dict)
            and isinstance(record.get("run"), str)
            and isinstance(record.get("argv"), list) and all(isinstance(a, str) for a in record["argv"])
            and isinstance(record.get("objects"), list) and all(isinstance(o, str) for o in record["objects"])
            and _is_digest(record.get("before")) and _is_digest(record.get("after"))
            and _is_files(record.get("inputs")) and _is_files(record.get("outputs"))
            and isinstance(record.get("order"), int))


_HISTORY = 200  # .blend states kept: a restart compares against at most this many saves


def _is_step(step) -> bool:
    return (isinstance(step, dict) and _is_digest(step.get("before")) and _is_digest(step.get("after"))
            and isinstance(step.get("order"), int))


def _load(blend: str) -> tuple[list[dict], list[dict]]:
    """(records, history), oldest first; none when there is no manifest of this version and shape."""
    try:
        with open(path_for(blend), encoding="utf-8") as stream:
            data = json.load(stream)
    except (OSError, ValueError):
        return [], []
    if not isinstance(data, dict) or data.get("version") != VERSION:
        return [], []
    records, history = data.get("records"), data.get("history")
    if not isinstance(records, list) or not isinstance(history, list):
        return [], []
    if not all(map(_is_record, records)) or not all(map(_is_step, history)):
        return [], []
    return sorted(records, key=lambda r: r["order"]), sorted(history, key=lambda r: r["order"])


def records(blend: str) -> list[dict]:
    """The file's records, oldest first."""
    return _load(blend)[0]


def write(blend: str, run: str, argv: list[str], objects: Iterable[str], before: Digest, after: Digest,
          inputs: dict[str, Digest | None], outputs: Iterable[str]) -> str:
    """Record that ``argv`` finished on ``blend`` in batch run ``run`` (replacing the record
    of the same command line); the manifest's path."""
    known, history = _load(blend)
    kept = [r for r in known if r["argv"] != list(argv)]
    order = max((r["order"] for r in [*known, *history]), default=0) + 1
    record = {
        "run": run,
        "argv": list(argv),
        "objects": list(objects),
        "before": before,
        "after": after,
        "inputs": inputs,
        "outputs": {os.path.abspath(p): digest(p) for p in outputs},
        "order": order,
    }
    if after != before:
        history = [*history, {"before": before, "after": after, "order": order}][-_HISTORY:]
    target = path_for(blend)
    beside = f"{target}.tmp-{os.getpid()}"
    try:
        with open(beside, "w", encoding="utf-8") as stream:
            json.dump({"version": VERSION, "records": [*kept, record], "history": history}, stream, indent=1)
        os.replace(beside, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(beside)
        raise
    return target


def find(blend: str, argv: list[str] | None = None, run: str | None = None) -> dict | None:
    """The record of command line ``argv`` (any, when None) written by batch run ``run`` (any, when None)."""
    found = [r for r in records(blend) if (argv is None or r["argv"] == list(argv)) and (run is None or r["run"] == run)]
    return found[-1] if found else None


class _Current:
    """A file's current content, hashed only when a recorded size matches."""

    def __init__(self, path: str):
        self.path = path
        try:
            self.size: int | None = os.stat(path).st_size
        except OSError:
            self.size = None
        self._digest: Digest | None = None

    def equals(self, recorded: Digest | None) -> bool:
        if recorded is None or self.size is None:
            return recorded is None and self.size is None
        if recorded[0] != self.size:
            return False
        if self._digest is None:
            self._digest = digest(self.path)
        return self._digest == recorded


def why_not_done(blend: str, argv: list[str]) -> str | None:
    """None when ``argv`` has finished on ``blend`` and nothing it read or wrote has changed
    since; else why it must run (for the progress line)."""
    known, history = _load(blend)
    mine = [r for r in known if r["argv"] == list(argv)]
    if not mine:
        return "no record of this command line"
    record = mine[-1]
    for path, recorded in record["outputs"].items():
        if not _Current(path).equals(recorded):
            return f"{path} is missing or changed since" if recorded else f"{path} was not written"
    for path, recorded in record["inputs"].items():
        if not _Current(path).equals(recorded):
            return f"{path}, which it reads, changed since"
    # The .blend as this command left it, or as the saves recorded after it left it.
    current, state = _Current(blend), record["after"]
    for later in [step for step in history if step["order"] > record["order"]]:
        if current.equals(state):
            return None
        if later["before"] == state:
            state = later["after"]
    return None if current.equals(state) else f"{os.path.basename(blend)} changed since"
