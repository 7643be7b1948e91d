"""``farm/openjd/bake.yaml``: the Open Job Description template, checked with ``openjd check``
and run with ``openjd run`` (PyPI openjd-cli, in the venv) on two .blend files here: one
task per file, each the real bin/shading-models (docs/farm.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from test_cli import LAUNCHER, REPO_ROOT, appended_object, blend_state, launcher_command, make_scene

OPENJD = Path(sys.executable).parent / "openjd"
TEMPLATE = REPO_ROOT / "farm" / "openjd" / "bake.yaml"


def openjd(*args: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(OPENJD), *args], capture_output=True, text=True, timeout=300, check=False, env=env,
                          cwd=cwd)


def test_the_template_passes_openjd_check():
    done = openjd("check", str(TEMPLATE))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "passes validation checks" in done.stdout
    summary = openjd("summary", str(TEMPLATE), "--output", "json", "-p", "ShadingModels=/x/bin/shading-models",
                     "-p", 'BlendFiles=["/x/a.blend", "/x/b.blend", "/x/c.blend"]')
    assert summary.returncode == 0, summary.stdout + summary.stderr
    steps = json.loads(summary.stdout)["steps"]
    assert [(s["name"], s["total_tasks"]) for s in steps] == [("RunOnEachFile", 3)]  # one task per file


def test_openjd_run_bakes_each_file_in_its_own_task(extension, tmp_path):
    a = make_scene(tmp_path / "a.blend")
    b = tmp_path / "b.blend"
    b.write_bytes(a.read_bytes())
    before = a.read_bytes()
    # The launcher's environment (this Python, this session's zip), which the session passes on.
    _, env = launcher_command(extension, [])
    files = json.dumps([str(a), str(b)])
    done = openjd("run", str(TEMPLATE), "-p", f"ShadingModels={LAUNCHER}", "-p", f"BlendFiles={files}",
                  "-p", "Options=--model flat --name OpenJD", "-p", "Save=yes", env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("Info: Baked Flat into 'OpenJD' on 1 object") == 2
    for path in (a, b):
        assert blend_state(path, before) == "new"
        assert "OpenJD" in appended_object(path, "Sphere").data.color_attributes
    # Save=no bakes and leaves the files as they are.
    saved = a.read_bytes()
    done = openjd("run", str(TEMPLATE), "-p", f"ShadingModels={LAUNCHER}", "-p", f"BlendFiles={json.dumps([str(a)])}",
                  "-p", "Options=--model gouraud --name Unsaved", "-p", "Save=no", env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Info: Baked Gouraud into 'Unsaved'" in done.stdout
    assert a.read_bytes() == saved
