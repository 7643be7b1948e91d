"""``bin/shading-models`` and ``batch`` on the files a pipeline hands them: one file by several
paths, symbolic links, a folder named like a .blend, several scenes, a pipe closed early,
and the batch parent's own footprint (docs/batch.md).

Every run is the real launcher in a subprocess; every .blend is checked afterwards with
``blend_state``: it opens, holds its old bytes or a save, and has the backup promised.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import time
from pathlib import Path

import bpy
import pytest

import scenes
from launcher import REPO_ROOT, appended_object, blend_state, launcher_command, leftovers, make_scene

EXIT_FAILED, EXIT_NO_FILE = 1, 3


def has_attribute(path: Path, obj: str, name: str) -> bool:
    return name in appended_object(path, obj).data.color_attributes


def test_a_file_given_twice_runs_once_and_its_original_is_the_backup(run, blend, tmp_path):
    """Issue item 1: ``batch --jobs 2 bake --save d.blend ./d.blend`` lost d.blend (4 of 14
    runs) or, always, the pre-batch original (the second save rotated the first into the
    backup). Issue item 9: a folder named dir.blend said "no such file"."""
    before = blend.read_bytes()
    other = tmp_path / "other.blend"
    other.write_bytes(before)
    (tmp_path / "link.blend").symlink_to("scene.blend")
    os.link(blend, tmp_path / "hard.blend")
    (tmp_path / "dir.blend").mkdir()
    done = run("batch", "--jobs", "2", "bake", "--model", "flat", "--name", "Once", "--save",
               "scene.blend", "./scene.blend", "link.blend", "hard.blend", "other.blend", "dir.blend")
    assert done.returncode == EXIT_FAILED, done.stdout + done.stderr  # dir.blend failed
    for duplicate in ("./scene.blend", "link.blend", "hard.blend"):
        assert f"shading-models batch: {duplicate} is the same file as scene.blend: it runs once" in done.stdout
    assert "bake on 3 files, 2 at a time" in done.stdout
    summary = done.stdout.splitlines()[-4:]
    assert summary[0].split()[:4] == ["scene.blend", "ok", "0", "yes"]
    assert summary[1].split()[:4] == ["other.blend", "ok", "0", "yes"]
    assert summary[2].split()[:4] == ["dir.blend", "FAILED", "3", "no"]
    assert summary[2].endswith("is a folder, not a .blend file: dir.blend")
    assert summary[3] == "2 ok, 1 failed; 2 saved"
    assert blend_state(blend, before) == "new"  # and scene.blend1 is the file from before the batch
    assert blend_state(other, before) == "new"
    assert has_attribute(blend, "Sphere", "Once")
    assert (tmp_path / "link.blend").is_symlink()
    assert (tmp_path / "hard.blend").read_bytes() == before  # the link kept the old inode: Blender renames
    assert leftovers(tmp_path) == []


def test_a_symbolic_link_is_saved_through_to_its_target(run, tmp_path):
    """Issue item 6: ``--save`` replaced the link with a regular file and never updated the
    target. The target is written, its backup beside it, its relative paths as they were."""
    texture = bpy.data.images.new("Texture", 4, 4)
    texture.source = "FILE"
    texture.filepath = "//textures/wood.png"
    texture.use_fake_user = True
    assets, shot = tmp_path / "assets", tmp_path / "shot"
    assets.mkdir()
    shot.mkdir()
    target = make_scene(assets / "scene.blend")
    before = target.read_bytes()
    link = shot / "link.blend"
    link.symlink_to(target)
    done = run(str(link), "bake", "--model", "flat", "--name", "Through", "--save")
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"Info: link.blend is a symbolic link: saved its target {target}" in done.stdout
    assert link.is_symlink() and link.resolve() == target
    assert blend_state(target, before) == "new"  # assets/scene.blend1 holds the old bytes
    assert not (shot / "link.blend1").exists()
    assert has_attribute(target, "Sphere", "Through")
    assert leftovers(tmp_path) == []
    bpy.ops.wm.open_mainfile(filepath=str(target), load_ui=False)
    assert bpy.data.images["Texture"].filepath == "//textures/wood.png"  # not remapped to the link's folder


def test_scene_picks_the_scene_and_the_saved_file_keeps_its_active_scene(run, cli, tmp_path, capsys):
    """Issue item 8: the active scene was baked, and the error did not name it."""
    make_scene(tmp_path / "unused.blend")  # Sphere, sun and camera in 'Scene'
    other = bpy.data.scenes.new("B")
    cube = scenes.cube("OnlyB")
    bpy.context.scene.collection.objects.unlink(cube)
    other.collection.objects.link(cube)
    for name in ("Sun", "Camera"):
        other.collection.objects.link(bpy.data.objects[name])
    other.camera = bpy.data.objects["Camera"]
    path = tmp_path / "two.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    before = path.read_bytes()
    done = run(str(path), "bake", "--objects", "OnlyB", "--model", "flat")
    assert done.returncode == EXIT_FAILED
    assert done.stderr.strip().splitlines()[-1] == (
        "shading-models bake: error: no object 'OnlyB' in the view layer 'ViewLayer' of scene 'Scene' "
        "(mesh objects: Sphere)"
    )
    done = run(str(path), "normals", "--scene", "Nope")
    assert done.returncode == EXIT_FAILED
    assert done.stderr.strip().splitlines()[-1] == (
        "shading-models normals: error: no scene 'Nope' in two.blend (scenes: 'B', 'Scene')"
    )
    done = run(str(path), "bake", "--scene", "B", "--objects", "OnlyB", "--model", "flat", "--name", "In B", "--save")
    assert done.returncode == 0, done.stdout + done.stderr
    assert blend_state(path, before) == "new"
    assert has_attribute(path, "OnlyB", "In B")
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    assert bpy.context.scene.name == "Scene"  # the file's active scene, as it was
    for command in cli.COMMANDS:  # every command has it
        assert cli.main([command, "--help"]) == 0
        assert "--scene NAME" in capsys.readouterr().out


def _bash(command: list[str], env: dict, cwd: Path, pipe_to: str) -> subprocess.CompletedProcess:
    """``COMMAND | PIPE_TO`` in bash, its exit code the command's own."""
    line = " ".join(f"'{part}'" for part in command) + f" | {pipe_to}; exit ${{PIPESTATUS[0]}}"
    return subprocess.run(["bash", "-c", line], cwd=cwd, env=env, capture_output=True, text=True, timeout=300,
                          check=False)


def test_a_pipe_closed_after_the_first_line_fails_nothing(extension, blend, tmp_path):
    """Issue item 4: ``… | head -1`` ended with exit 1 and BrokenPipeError from a progress print,
    nothing saved."""
    before = blend.read_bytes()
    command, env = launcher_command(extension, [str(blend), "bake", "--target", "image", "--resolution", "1024",
                                                "--save"])
    done = _bash(command, env, tmp_path, "head -1")
    assert done.returncode == 0, done.stdout + done.stderr
    assert len(done.stdout.splitlines()) == 1
    assert "BrokenPipeError" not in done.stderr and "Exception ignored" not in done.stderr
    assert blend_state(blend, before) == "new"


def test_main_survives_a_closed_pipe_and_gives_the_streams_back(cli, tmp_path, monkeypatch):
    """Issue item 4 for ``blender --command``: its progress lines go to Blender's stdout."""
    make_scene(tmp_path / "open.blend", keep_open=True)
    reader, writer = os.pipe()
    os.close(reader)
    closed = os.fdopen(writer, "w")
    monkeypatch.setattr(sys, "stdout", closed)
    try:
        assert cli.main(["bake", "--model", "flat", "--name", "Piped"]) == 0
        assert sys.stdout is closed  # Blender goes on after the command with its own streams
    finally:
        closed.close()
    assert "Piped" in bpy.data.objects["Sphere"].data.color_attributes


def _memory(pid: int) -> tuple[int, bool]:
    """(VmHWM in bytes, whether bpy's library is mapped) of a running process."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return 0, False
    # A process that is exiting (a zombie) has no memory lines left: nothing to count.
    peak = next((int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmHWM")), 0)
    return peak, "/bpy/" in maps


def test_the_batch_parent_runs_without_blender_and_survives_a_closed_pipe(extension, blend, tmp_path):
    """Issue items 10 and 4: the parent imported all of bpy (283 MB) only to dispatch; its
    progress lines must not fail a batch when its reader goes away."""
    paths = [blend, tmp_path / "b.blend"]
    paths[1].write_bytes(blend.read_bytes())
    before = blend.read_bytes()
    command, env = launcher_command(extension, ["batch", "--jobs", "2", "bake", "--model", "flat", "--save",
                                                *map(str, paths)])
    process = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = process.stdout.readline()
    process.stdout.close()  # as `| head -1` does
    peak, loads_bpy = 0, False
    while process.poll() is None:
        sample = _memory(process.pid)
        peak, loads_bpy = max(peak, sample[0]), loads_bpy or sample[1]
        time.sleep(0.05)
    err = process.stderr.read().decode()
    process.stderr.close()
    assert process.returncode == 0, err
    assert first.startswith(b"shading-models batch: bake on 2 files")
    assert "BrokenPipeError" not in err
    assert not loads_bpy, "the batch parent mapped bpy's library"
    assert 0 < peak < 100 << 20, f"the batch parent peaked at {peak / 2**20:.0f} MiB"
    for path in paths:
        assert blend_state(path, before) == "new"


def test_every_exit_code_is_in_help_and_in_the_docs(cli, capsys):
    """Issue item 9: 130, the workers' -N and 139 were missing from docs/batch.md and --help."""
    codes = importlib.import_module(cli.__name__ + ".exit_codes")
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    table = (REPO_ROOT / "docs" / "batch.md").read_text()
    for code in codes.EXIT_CODES:
        assert f"\n  {code:>3}  " in out, f"exit code {code} missing from --help"
        assert f"\n| {code} |" in table, f"exit code {code} missing from docs/batch.md's table"
    assert "| -N |" in table  # a batch worker ended by signal N
    assert codes.describe(-9) == "killed by SIGKILL" and codes.describe(-11) == "crashed (SIGSEGV)"
    assert codes.describe(-15) == "stopped by SIGTERM" and codes.describe(3) == "exit 3"



def _images(path: Path) -> list[str]:
    with bpy.data.libraries.load(str(path)) as (source, _target):
        return list(source.images)


def test_two_runs_on_one_file_take_turns_and_both_bakes_are_kept(extension, blend, tmp_path):
    """Issue 26, item 2: two runs that save one file (here a one-file run and a batch, started
    together) both said "ok, saved"; the file held one bake, FILE.blend1 the other's. Now the
    one that comes second waits for the first, says so, and reads the file the first saved."""
    # The first holds the file for seconds of ambient occlusion, and the second starts a second
    # later (a plain 4096² bake had ended before the batch's worker reached the file)
    first, env = launcher_command(extension, [str(blend), "bake", "--target", "image", "--resolution", "1024",
                                              "--model", "phong", "--ambient-occlusion", "--ao-samples", "32",
                                              "--margin", "0", "--name", "First", "--save"])
    second, _ = launcher_command(extension, ["batch", "--verbose", "bake", "--model", "flat", "--name", "Second",
                                             "--save", str(blend)])
    runs = []
    for command in (first, second):
        runs.append(subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True))
        time.sleep(1.0)
    said = [run.communicate(timeout=300) for run in runs]
    for run, (out, err) in zip(runs, said, strict=True):
        assert run.returncode == 0, out + err
    waited = ["Info: waiting for scene.blend: another run holds it" in out for out, _ in said]
    assert waited.count(True) == 1, said
    assert "First" in _images(blend) and has_attribute(blend, "Sphere", "Second")  # both bakes
    backup = blend.with_name("scene.blend1")  # the save of the run that went first, which the other read
    assert ("First" in _images(backup)) != has_attribute(backup, "Sphere", "Second")
    assert leftovers(tmp_path) == []


def test_files_and_outputs_that_cannot_go_together_are_refused_before_any_runs(run, extension, tmp_path, installed):
    """Issue 26, item 3: two files with one --output (no {blend}) overwrote each other's bake,
    and a.blend's manifest claimed a_x.blend's image (its {blend}_{object} matched, by
    modification time); item 11: a second '--' or an x.blend1 ended the batch with a usage
    error after other files had run. Now these are refused before any file runs, and a run
    records only the files it wrote (named after its own objects, new since it started)."""
    manifest = installed("addon.cli.manifest")
    make_scene(tmp_path / "a.blend")
    (tmp_path / "b.blend").write_bytes((tmp_path / "a.blend").read_bytes())
    (tmp_path / "a_x.blend").write_bytes((tmp_path / "a.blend").read_bytes())
    shared = run("batch", "bake", "--target", "image", "--resolution", "64", "--output", "//bakes/{object}.png",
                 "a.blend", "b.blend")
    assert shared.returncode == 2, shared.stdout + shared.stderr
    assert shared.stderr.strip() == (
        "shading-models batch: error: --output //bakes/{object}.png names the same files for a.blend and b.blend: "
        "one bake would overwrite the other's; put {blend} in it (--output //bakes/{object}_{blend}.png)")
    for args in (["bake", "--", "a.blend", "--", "b.blend"], ["bake", "a.blend", "b.blend1"]):
        refused = run("batch", *args)
        assert refused.returncode == 2 and "error: " in refused.stderr, refused.stdout + refused.stderr
    assert "a second '--'" in run("batch", "bake", "--", "a.blend", "--", "b.blend").stderr
    assert not (tmp_path / "bakes").exists() and not list(tmp_path.glob("*.json")) and not list(tmp_path.glob("*.blend1"))
    bake = ["bake", "--target", "image", "--resolution", "64", "--output", "//out/{blend}_{object}.png"]
    assert run("batch", *bake, "a_x.blend").returncode == 0
    theirs = tmp_path / "out" / "a_x_Sphere.png"
    ahead = time.time_ns() + 3600 * 10**9  # as a file server whose clock is ahead leaves it
    os.utime(theirs, ns=(ahead, ahead))
    done = run("batch", *bake, "a.blend")
    assert done.returncode == 0, done.stdout + done.stderr
    record = manifest.find(str(tmp_path / "a.blend"))
    assert sorted(record["outputs"]) == [str(tmp_path / "out" / "a_Sphere.png")]


def test_a_file_named_like_an_option_is_a_file_and_odd_names_fill_outputs_safely(run, blend, tmp_path):
    """Issue 26, item 11: a file named -old.blend was taken for an option by its worker, whose
    usage error ended the batch with 2 and no summary after the others had been saved. And
    the command line filled {blend} with the name as it is: a newline went into a file name."""
    for name in ("-old.blend", "new\nline.blend"):
        (tmp_path / name).write_bytes(blend.read_bytes())
    done = run("batch", "--jobs", "2", "bake", "--target", "image", "--resolution", "64", "--output",
               "//out/{blend}.png", "--save", "--", "scene.blend", "-old.blend", "new\nline.blend")
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines()[-1] == "3 ok, 0 failed; 3 saved"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["-old.png", "new_line.png", "scene.png"]


@pytest.mark.slow
def test_two_restarts_with_skip_done_bake_a_file_once(extension, blend, tmp_path):
    """Two batches restarted with --skip-done at once (a farm job submitted twice) both found
    the file not done; the second then baked and saved it again, rotating the original out of
    FILE.blend1. The second now waits for the file, looks again, and finds it done."""
    before = blend.read_bytes()
    bake = ["batch", "--verbose", "--skip-done", "bake", "--target", "image", "--resolution", "4096", "--margin", "0",
            "--save", str(blend)]
    command, env = launcher_command(extension, bake)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    first = subprocess.Popen(command, cwd=tmp_path, env={**env, "TMPDIR": str(tmp)}, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    installed = "shading-models-cli-*/extensions/user_default/shading_models/addon/cli"
    deadline = time.monotonic() + 120  # its worker's Blender has started: it takes the file next, and bakes 4096²
    while not any(tmp.glob(installed)) and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.05)
    second = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0 and second.returncode == 0, out + err + second.stdout + second.stderr
    assert "Info: done already: another batch finished it while this one waited for it" in second.stdout, second.stdout
    assert blend_state(blend, before) == "new"  # saved once: FILE.blend1 is the file from before both
