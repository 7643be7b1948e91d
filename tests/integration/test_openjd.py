"""``farm/openjd/bake.yaml``: the Open Job Description template, checked with ``openjd check``
and run with ``openjd run`` (PyPI openjd-cli, in the venv) on two .blend files here: one
task per file, each the real bin/shading-models (docs/farm.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from launcher import LAUNCHER, REPO_ROOT, appended_object, blend_state, launcher_command, make_scene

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


# Names and options a farm sees: an apostrophe, the shell's own syntax (which must stay text),
# blanks. Before the fix the template pasted them into bash inside single quotes.
HOSTILE_NAMES = ("Bob's scene.blend", "x'$(touch PWNED_NAME)'.blend", 'q"`touch PWNED_TICK`"; $HOME.blend')


def test_hostile_file_names_and_options_are_passed_as_they_are_and_run_nothing(extension, tmp_path):
    source = make_scene(tmp_path / "source.blend")
    paths = [tmp_path / name for name in HOSTILE_NAMES]
    for path in paths:
        path.write_bytes(source.read_bytes())
    _, env = launcher_command(extension, [])
    # Two lines (the second once dropped), a quoted name holding $(…), and a quoted blank.
    options = "--model flat\n--name '$(touch PWNED_OPTION) x'"
    # A parameter file: openjd's -p KEY=VALUE takes no value of two lines.
    parameters = tmp_path / "parameters.json"
    parameters.write_text(json.dumps({"ShadingModels": str(LAUNCHER), "BlendFiles": list(map(str, paths)),
                                      "Options": options, "Save": "yes"}))
    done = openjd("run", str(TEMPLATE), "-p", f"file://{parameters}", env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("Info: Baked Flat into '$(touch PWNED_OPTION) x' on 1 object") == len(paths), done.stdout
    assert not list(tmp_path.rglob("PWNED*")), "a command in a parameter ran"
    for path in paths:
        assert "$(touch PWNED_OPTION) x" in appended_object(path, "Sphere").data.color_attributes, path.name


def test_options_that_cannot_be_split_fail_the_task_saying_why(extension, tmp_path):
    blend = make_scene(tmp_path / "a.blend")
    before = blend.read_bytes()
    _, env = launcher_command(extension, [])
    done = openjd("run", str(TEMPLATE), "-p", f"ShadingModels={LAUNCHER}", "-p", f"BlendFiles={json.dumps([str(blend)])}",
                  "-p", "Options=--model flat --name 'Unclosed", "-p", "Save=yes", env=env, cwd=tmp_path)
    assert done.returncode != 0
    assert "the Options parameter cannot be split into words" in done.stdout + done.stderr
    assert blend.read_bytes() == before
