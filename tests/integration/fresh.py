"""A .blend opened in a fresh Blender process, as an artist reopens a file the next day.

``in_fresh_process(extension, blend, code, **values)`` starts a new bpy process (the
built zip installed into a throwaway user folder, tools/blender_env.py), opens ``blend``
and runs ``code`` with ``bpy``, ``np``, ``values`` (a dict of the keyword arguments,
JSON) and ``select_only(*objects)`` (the first active) in scope; whatever ``code`` passes to ``result(...)`` comes back (JSON). Nothing of
this process (the add-on's caches, runtime-only data, IDs that were never saved) can
hide a loss there. Each call costs the start-up of Blender (one to three seconds), so
tests use few.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MARK = "FRESH-RESULT "

PRELUDE = f"""
import json, sys
sys.path.insert(0, {str(REPO / "tools")!r})
import blender_env
bpy = blender_env.start("shading-models-fresh-")
import numpy as np
values = json.loads(sys.argv[1])
def result(value):
    print({MARK!r} + json.dumps(value), flush=True)
def select_only(*objects):
    for other in bpy.context.view_layer.objects:
        other.select_set(other in objects)
    bpy.context.view_layer.objects.active = objects[0]
if values.get("blend"):
    assert bpy.ops.wm.open_mainfile(filepath=values["blend"]) == {{"FINISHED"}}
"""


def in_fresh_process(extension, blend: Path | None, code: str, **values) -> object:
    """Run ``code`` in a new Blender process on ``blend`` (None: the empty start-up file); its ``result``."""
    script = PRELUDE + textwrap.dedent(code) + "\nblender_env.leave(0)\n"
    env_values = {"blend": str(blend) if blend is not None else "", **values}
    done = subprocess.run(
        [sys.executable, "-c", script, json.dumps(env_values)],
        env={**os.environ, "SHADING_MODELS_ZIP": str(extension.zip_path)},
        capture_output=True, text=True, timeout=600, check=False,
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith(MARK)]
    if done.returncode != 0 or len(lines) != 1:
        raise AssertionError(f"the fresh process failed (exit {done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    return json.loads(lines[0][len(MARK):])

