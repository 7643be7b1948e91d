"""Stopping ``bin/shading-models`` and its batches: Ctrl-C and SIGTERM at start-up, mid-bake,
mid-write and mid-save, and a batch parent killed outright (docs/batch.md, "Stopping a run").

Each test starts the real launcher in a subprocess (with its own $TMPDIR), sends the signal
itself to the process it started, at a moment it sees on disk or on the output, and then
checks what is left: every .blend opens and holds either its old bytes (no backup made) or
a save (with ``FILE.blend1`` holding the old bytes), nothing half-written is left
(``FILE.blend@``, hidden ``.NAME.tmp-…`` images) and the throwaway user folders are gone.
A process that was stopped ends by the signal it got (``-N`` here, 128 + N in a shell).
"""

from __future__ import annotations

import os
import shutil
import signal
import time
from pathlib import Path

import pytest

from launcher import blend_state, leftovers, wait_for

INSTALLED = "shading-models-cli-*/extensions/user_default/shading_models/addon/cli"


def copies(first: Path, *names: str) -> list[Path]:
    """``first`` and copies of it (other inodes) beside it."""
    paths = [first]
    for name in names:
        paths.append(first.with_name(name))
        shutil.copyfile(first, paths[-1])
    return paths


def summary_rows(out: str) -> dict[str, list[str]]:
    """The batch summary's rows by file: [status, exit, saved, …]."""
    lines = out.splitlines()
    start_at = next(i for i, line in enumerate(lines) if line.startswith("Summary: ")) + 2
    rows = {}
    for line in lines[start_at:]:
        if not line.startswith("  "):
            break
        file, rest = line.split(None, 1)
        status = "not run" if rest.startswith("not run") else rest.split()[0]
        rows[Path(file).name] = [status, *rest.removeprefix(status).split()]
    return rows


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# --- one file ------------------------------------------------------------------------------------


def test_ctrl_c_while_blender_starts_stops_before_the_file_is_opened(start, blend, tmp_path):
    """Issue item 2: Blender's start-up swallowed the KeyboardInterrupt (exit 0, then baked and
    saved) or crashed (139). Now the signal waits until the start-up is over."""
    before = blend.read_bytes()
    process, tmpdir = start(str(blend), "bake", "--model", "flat", "--save", slow_start=True)
    # The user folder is made just before `import bpy`, which takes half a second (here
    # seconds more: launcher.slow_import_of_bpy).
    if not wait_for(lambda: any(tmpdir.glob("shading-models-cli-*")), process):
        pytest.fail("the launcher ended before it made its user folder: " + "".join(process.communicate()))
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == -signal.SIGINT, out + err  # a shell shows 130
    assert err.strip().splitlines()[-1] == (
        f"shading-models bake: error: stopped by SIGINT (Ctrl-C) before {blend} was opened: nothing was done"
    ), out + err
    assert "Traceback" not in out + err
    assert blend_state(blend, before) == "old"
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []


@pytest.mark.parametrize("signum", [signal.SIGHUP, signal.SIGINT])
def test_a_stop_signal_the_caller_ignores_stays_ignored(start, blend, signum):
    """Under nohup (SIGHUP ignored), or as a script's background job (SIGINT ignored), the
    run does not stop on that signal, sent while Blender starts or during the bake: it
    bakes and saves. (Before, the handler the CLI installed stopped it during the bake.)"""
    process, tmpdir = start(str(blend), "bake", "--target", "image", "--resolution", "2048", "--margin", "0", "--save",
                            ignored=(signum,))
    if not wait_for(lambda: any(tmpdir.glob("shading-models-cli-*")), process):
        pytest.fail("the launcher ended before it made its user folder: " + "".join(process.communicate()))
    process.send_signal(signum)  # held back while Blender starts, then let through
    for line in process.stdout:
        if line.startswith("Shading Models:"):  # the bake's first progress line
            break
    else:
        pytest.fail("no progress line: " + process.communicate()[1])
    process.send_signal(signum)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 0, out + err
    assert "Saved" in out and "stopped by" not in err, out + err


def test_ctrl_c_during_a_bake_stops_it_unsaved(start, blend, tmp_path, files):
    """Issue item 2: a Ctrl-C mid-bake ended with exit 1 and a bare 'Python: Traceback'."""
    before = blend.read_bytes()
    process, tmpdir = start(str(blend), "bake", "--target", "image", "--resolution", "2048", "--margin", "0",
                            "--output", "//out/{object}.exr", "--save")
    for line in process.stdout:
        if line.startswith("Shading Models:"):  # the bake's first progress line
            break
    else:
        pytest.fail("no progress line: " + process.communicate()[1])
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == -signal.SIGINT, out + err
    assert err.strip().splitlines()[-1] == (
        "shading-models bake: error: stopped by SIGINT (Ctrl-C) during bake: scene.blend is unchanged"
    ), out + err
    assert blend_state(blend, before) == "old"
    for image in (tmp_path / "out").glob("*"):  # all or nothing: a file written whole, or none
        assert files.read_pixels(image).shape == (2048, 2048, 4)
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []


def test_sigterm_while_an_image_file_is_written_removes_its_temporary_file(start, blend, tmp_path, files):
    """Issue item 5: SIGTERM mid-write left a hidden 0-byte ``out/.Sphere.tmp-PID-….exr``."""
    before = blend.read_bytes()
    process, tmpdir = start(str(blend), "bake", "--target", "image", "--resolution", "2048", "--margin", "0",
                            "--output", "//out/{object}.exr")
    out_folder = tmp_path / "out"
    if not wait_for(lambda: any(out_folder.glob(".Sphere.tmp-*")), process):
        pytest.fail("no temporary image file seen: " + "".join(process.communicate()))
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    assert process.returncode == -signal.SIGTERM, out + err
    assert err.strip().splitlines()[-1] == "shading-models bake: error: stopped by SIGTERM during bake", out + err
    assert blend_state(blend, before) == "old"
    target = out_folder / "Sphere.exr"
    assert not target.exists() or files.read_pixels(target).shape == (2048, 2048, 4)
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []


def test_sigterm_while_the_blend_is_saved_lets_the_save_finish(start, blend, tmp_path):
    """Issue item 5: SIGTERM mid-save left a truncated ``f.blend@``. A save that has begun
    finishes (Blender writes ``f.blend@``, then renames it over ``f.blend``)."""
    before = blend.read_bytes()
    process, tmpdir = start(str(blend), "bake", "--target", "image", "--resolution", "4096", "--margin", "0",
                            "--save")
    saving = blend.with_name("scene.blend@")
    if not wait_for(saving.exists, process):
        pytest.fail("no scene.blend@ seen: " + "".join(process.communicate()))
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    assert 'Info: Saved "scene.blend"' in out, out + err
    if process.returncode != 0:  # the signal came while saving (a save that ends first is a race, not a fault)
        assert process.returncode == -signal.SIGTERM, out + err
        assert err.strip().splitlines()[-1] == (
            "shading-models bake: error: stopped by SIGTERM while saving: the save finished, scene.blend is saved"
        ), out + err
    assert blend_state(blend, before) == "new"
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []


# --- batch ---------------------------------------------------------------------------------------


def test_sigterm_to_a_batch_stops_its_workers_and_says_what_was_saved(start, blend, tmp_path):
    """Issue item 3: the parent left without a summary while its workers went on and saved
    unreported. Stopped as the first worker saves: that save finishes, the other worker stops
    saved or not, two files never start; the summary and each file agree."""
    paths = copies(blend, "b.blend", "c.blend", "d.blend")
    before = blend.read_bytes()
    process, tmpdir = start("batch", "--jobs", "2", "bake", "--target", "image", "--resolution", "4096",
                            "--margin", "0", "--save", *map(str, paths))
    if not wait_for(lambda: any(tmp_path.glob("*.blend@")), process):
        pytest.fail("no save seen: " + "".join(process.communicate()))
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=180)
    assert process.returncode == -signal.SIGTERM, out + err
    rows = summary_rows(out)
    assert sorted(rows) == ["b.blend", "c.blend", "d.blend", "scene.blend"], out
    saved = [name for name, row in rows.items() if row[2] == "yes"]
    assert saved, out  # the save that was under way
    for path in paths:
        row = rows[path.name]
        assert blend_state(path, before) == ("new" if row[2] == "yes" else "old"), (path, row)
        assert row[0] in ("ok", "stopped", "not run"), row
    assert [rows[name][0] for name in ("c.blend", "d.blend")] == ["not run", "not run"]
    assert err.strip().splitlines()[-1] == (
        f"shading-models batch: error: stopped by SIGTERM: of 4 files, {len(saved)} saved, "
        f"{2 - len(saved)} not saved, 2 never started"
    ), out + err
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []


def test_ctrl_c_to_a_batch_whose_workers_are_starting(start, blend, tmp_path):
    """Issue item 3: workers still starting went on and saved after the Ctrl-C."""
    paths = copies(blend, "b.blend", "c.blend")
    before = blend.read_bytes()
    process, tmpdir = start("batch", "--jobs", "2", "bake", "--model", "flat", "--save", *map(str, paths))
    if not wait_for(lambda: len(list(tmpdir.glob("shading-models-cli-*"))) == 2, process):
        pytest.fail("the workers' user folders were not seen: " + "".join(process.communicate()))
    process.send_signal(signal.SIGINT)  # as a terminal's Ctrl-C: the workers are in their own process group
    out, err = process.communicate(timeout=120)
    assert process.returncode == -signal.SIGINT, out + err
    rows = summary_rows(out)
    assert [rows[p.name][:3] for p in paths] == [["stopped", "-2", "no"]] * 2 + [["not run", "-", "no"]], out
    assert "stopped by SIGINT (Ctrl-C) before" in out  # the workers' own reason, in the summary
    for path in paths:
        assert blend_state(path, before) == "old"
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []


def test_the_workers_stop_when_their_batch_is_killed(start, blend, tmp_path):
    """Issue item 3: on SIGTERM the workers were orphaned. Even a SIGKILL of the parent, which
    no handler sees, stops them now (the kernel sends them SIGTERM: PR_SET_PDEATHSIG)."""
    paths = copies(blend, "b.blend")
    before = blend.read_bytes()
    process, tmpdir = start("batch", "--jobs", "2", "bake", "--target", "image", "--resolution", "2048",
                            "--margin", "0", "--save", *map(str, paths))
    if not wait_for(lambda: len(list(tmpdir.glob(INSTALLED))) == 2, process):
        pytest.fail("the workers did not start: " + "".join(process.communicate()))
    workers = children(process.pid)
    assert len(workers) == 2, workers
    process.kill()
    process.communicate(timeout=60)
    deadline = time.monotonic() + 60
    while any(map(running, workers)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(map(running, workers)), "workers still run after their batch was killed"
    for path in paths:
        assert blend_state(path, before) in ("old", "new")
    assert leftovers(tmp_path) == [] and sorted(tmpdir.iterdir()) == []
    assert os.environ.get("SHADING_MODELS_BATCH_PARENT") is None  # only ever set for workers
