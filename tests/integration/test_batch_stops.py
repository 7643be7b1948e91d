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
import subprocess
import sys
import time
from pathlib import Path

import pytest

import launcher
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
    if not wait_for(lambda: any(tmp_path.glob("scene.blend@*")), process):  # Blender writes it as @@, then @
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
    if not wait_for(lambda: any(tmp_path.glob("*.blend@*")), process):  # Blender writes FILE.blend@@, then @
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


@pytest.mark.slow
def test_a_timeout_stops_a_file_in_order_and_kills_a_hung_one(start, blend, tmp_path):
    """Issue 26, item 7: there was no timeout, and a hung worker could not be stopped.
    ``--timeout 3``: a worker past it gets SIGTERM and stops in order (its file unchanged);
    one that does not stop (here SIGSTOPped, as if hung in Blender's C code) is killed 10 s
    later. Both fail with the reason; the batch ends with its summary."""
    paths = copies(blend, "b.blend")
    before = blend.read_bytes()
    # Phong with 256 occlusion rays per texel at 1024²: minutes of work, so neither worker can finish in 3 s
    # (a plain 4096² bake took 2.9 s on a quiet machine and this test failed)
    process, tmpdir = start("batch", "--jobs", "2", "--timeout", "3", "bake", "--target", "image", "--resolution",
                            "1024", "--margin", "0", "--model", "phong", "--ambient-occlusion", "--ao-samples", "256", "--save",
                            *map(str, paths))
    if not wait_for(lambda: len(list(tmpdir.glob(INSTALLED))) == 2, process):
        pytest.fail("the workers did not start: " + "".join(process.communicate()))
    hung = next(pid for pid in children(process.pid) if "b.blend" in Path(f"/proc/{pid}/cmdline").read_text())
    os.kill(hung, signal.SIGSTOP)
    try:
        out, err = process.communicate(timeout=120)
    finally:
        if running(hung):
            os.kill(hung, signal.SIGKILL)
    assert process.returncode == 1, out + err
    rows = summary_rows(out)
    assert [rows[name][:3] for name in ("scene.blend", "b.blend")] == [["FAILED", "-15", "no"], ["FAILED", "-9", "no"]], out
    assert "timed out after 3 s (--timeout): stopped by SIGTERM" in out
    assert "timed out after 3 s (--timeout): killed: it had not stopped 10 s after SIGTERM" in out
    for path in paths:
        assert blend_state(path, before) == "old"
    assert leftovers(tmp_path) == []
    assert err.strip().splitlines()[-1] == "shading-models batch: error: 2 of 2 files failed"


def test_a_second_signal_kills_the_workers_a_batch_waits_for(start, blend, tmp_path):
    """Issue 26, item 7: a worker that did not stop kept its batch waiting for ever, Ctrl-C
    or not. The first signal is passed on; a second kills the workers still running, and
    the batch ends with its summary."""
    before = blend.read_bytes()
    process, tmpdir = start("batch", "bake", "--model", "flat", "--save", str(blend))
    if not wait_for(lambda: len(list(tmpdir.glob(INSTALLED))) == 1, process):
        pytest.fail("the worker did not start: " + "".join(process.communicate()))
    (worker,) = children(process.pid)
    os.kill(worker, signal.SIGSTOP)  # hung: the batch's SIGTERM cannot reach its handler
    process.send_signal(signal.SIGTERM)
    time.sleep(1.0)
    assert process.poll() is None  # waiting for the worker, as it should
    process.send_signal(signal.SIGTERM)
    try:
        out, err = process.communicate(timeout=60)
    finally:
        if running(worker):
            os.kill(worker, signal.SIGKILL)
    assert process.returncode == -signal.SIGTERM, out + err
    assert summary_rows(out)["scene.blend"][:3] == ["stopped", "-9", "no"], out
    assert "killed after the stop signal" in out
    assert blend_state(blend, before) == "old"
    assert err.strip().splitlines()[-1] == ("shading-models batch: error: stopped by SIGTERM: of 1 file, 0 saved, "
                                            "1 not saved, 0 never started")


def test_the_launchers_tests_start_get_the_stop_signals_even_when_the_runner_ignores_sigint(tmp_path):
    """Issue 22, item 8: run as a script's background job (which starts with SIGINT
    ignored), the Ctrl-C tests failed: the launcher they start inherited the ignored SIGINT
    and, by design, kept it ignored. The ``start`` fixture gives it the stop signals at their
    defaults (unless a test asks for one ignored)."""
    show = [sys.executable, "-c", "print(int([l for l in open('/proc/self/status') if l.startswith('SigIgn')][0]"
            ".split()[1], 16))"]
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        given = [int(subprocess.run(show, capture_output=True, text=True, check=True, preexec_fn=setup).stdout)
                 for setup in (launcher.stop_signals(), launcher.stop_signals((signal.SIGHUP,)))]
    finally:
        signal.signal(signal.SIGINT, previous)
    bit = {signum: 1 << (signum - 1) for signum in launcher.STOP_SIGNALS}
    assert given[0] & bit[signal.SIGINT] == 0 and given[1] & bit[signal.SIGINT] == 0
    assert given[1] & bit[signal.SIGHUP] and not given[0] & bit[signal.SIGHUP]
