"""``--save`` keeps what File → Save keeps and never writes a file it cannot read back: the
file's UI (issue 21, item 1), a file from a newer Blender (issue 26, item 6), a save that
does not fit (``ulimit -f``, issue 26, item 11); Blender's log only with ``--verbose``.

Every run is the real launcher in a subprocess; the UI is read back in a fresh Python
process that opens the file with its UI, as Blender does when an artist opens it.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import scenes
from launcher import appended_object, blend_state, launcher_command, leftovers, make_scene

EXIT_SAVE = 4

_UI = """
import json, sys, bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=True)
window = bpy.context.window_manager.windows[0]
print(json.dumps({
    "workspaces": sorted(w.name for w in bpy.data.workspaces),
    "active": window.workspace.name,
    "editors": {s.name: sorted(a.type for a in s.areas) for s in bpy.data.screens},
    "shading": sorted({sp.shading.type for s in bpy.data.screens for a in s.areas for sp in a.spaces
                       if sp.type == "VIEW_3D"}),
}))
"""


def ui_of(path: Path) -> dict:
    """The file's workspaces, active workspace, editors and 3D-view shading, as a fresh
    Blender opening it with its UI sees them."""
    done = subprocess.run([sys.executable, "-c", _UI, str(path)], capture_output=True, text=True, timeout=120,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def artist_file(path: Path) -> Path:
    """The test scene as an artist leaves it: the Layout workspace renamed, Sculpting
    deleted, the 3D views in Material Preview, an Image Editor where the Timeline was."""
    workspaces = bpy.data.workspaces
    workspaces["Layout"].name = "Artist Layout"
    bpy.data.batch_remove([workspaces["Sculpting"]])
    bpy.context.window.workspace = workspaces["Artist Layout"]
    for screen in bpy.data.screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    space.shading.type = "MATERIAL"
    layout = bpy.context.window.screen
    min(layout.areas, key=lambda a: a.height).type = "IMAGE_EDITOR"
    return make_scene(path)


def test_save_keeps_the_file_s_ui_as_file_save_does(run, tmp_path):
    """Issue 21, item 1: --save (bake, and batch, whose workers farm runs use) opened the file
    without its UI and wrote the factory workspaces back: the renamed workspace gone, the
    deleted one back, Material Preview back to Solid."""
    path = artist_file(tmp_path / "artist.blend")
    (tmp_path / "batched.blend").write_bytes(path.read_bytes())
    expected = ui_of(path)
    assert "Artist Layout" in expected["workspaces"] and "Sculpting" not in expected["workspaces"]
    assert expected["active"] == "Artist Layout" and expected["shading"] == ["MATERIAL"]
    done = run(str(path), "bake", "--model", "flat", "--name", "Kept", "--save")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Read blend" not in done.stdout  # Blender's log: only with --verbose (issue 26, item 12)
    batched = run("batch", "--verbose", "bake", "--verbose", "--model", "flat", "--name", "Kept", "--save", "batched.blend")
    assert batched.returncode == 0, batched.stdout + batched.stderr
    assert 'Read blend: "' in batched.stdout  # the command's --verbose, in the worker's output
    for saved in (path, tmp_path / "batched.blend"):
        assert ui_of(saved) == expected, saved.name
        assert "Kept" in appended_object(saved, "Sphere").data.color_attributes


def newer_than_this(path: Path) -> Path:
    """The test scene as a newer Blender (its version's minor 99) writes it: saved
    uncompressed, the version in the header raised."""
    make_scene(path)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True, compress=False)
    path.with_name(path.name + "1").unlink()  # the backup of the first save
    data = path.read_bytes()
    header = re.match(rb"BLENDER[\w-]*?v(\d{3,4})", data)
    digits = header.group(1)
    newer = (b"%d99" % bpy.app.version[0]).rjust(len(digits), b"0")
    path.write_bytes(data[:header.start(1)] + newer + data[header.end(1):])
    return path


def test_a_file_from_a_newer_blender_is_said_and_not_saved_unless_asked(run, tmp_path):
    """Issue 26, item 6: a .blend saved by a newer Blender was baked and saved with exit 0;
    Blender's "expect loss of data" showed only with --verbose."""
    path = newer_than_this(tmp_path / "newer.blend")
    before = path.read_bytes()
    version = f"{bpy.app.version[0]}.99"
    done = run(str(path), "bake", "--model", "flat", "--save")
    assert done.returncode == EXIT_SAVE, done.stdout + done.stderr
    assert (f"Warning: newer.blend was saved by a newer Blender ({version}) than this one "
            f"({bpy.app.version_string}): Blender reads what it knows of it and drops the rest") in done.stdout
    assert done.stderr.strip().splitlines()[-1] == (
        f"shading-models bake: error: refusing to --save newer.blend: Blender {version} wrote it, and this Blender "
        f"({bpy.app.version_string}) would drop what it does not know; bake it with Blender {version} or newer, or "
        "add --allow-downgrade to save it anyway")
    assert blend_state(path, before) == "old"
    done = run("batch", "bake", "--model", "flat", "--name", "Down", "--save", "--allow-downgrade", "newer.blend")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "was saved by a newer Blender" in done.stdout.splitlines()[-2]  # the summary's row says it
    assert blend_state(path, before) == "new"
    assert "Down" in appended_object(path, "Sphere").data.color_attributes


@pytest.mark.slow
def test_a_save_that_does_not_fit_leaves_the_file_as_it_was_and_says_why(extension, tmp_path):
    """Issue 26, item 11: under ``ulimit -f`` (or a full disk) Blender renamed a compressed
    file it could not write whole over the .blend, cut short and unreadable, and said
    "Saved" (exit 0); an uncompressed one said "…: Success". Now the save is read back
    before it replaces the file."""
    scenes.uv_sphere("Dense", segments=256, rings=128)  # 1.2 MB compressed (the old save: exit 0, the file cut short)
    path = tmp_path / "big.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    before = path.read_bytes()
    kilobytes = len(before) * 9 // 10 // 1024
    command, env = launcher_command(extension, [str(path), "bake", "--model", "flat", "--save"])
    line = f"ulimit -f {kilobytes} && exec " + " ".join(f"'{part}'" for part in command)
    done = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                          check=False)
    assert done.returncode == EXIT_SAVE, done.stdout + done.stderr
    said = done.stderr.strip().splitlines()[-1]
    assert said.startswith(f"shading-models bake: error: cannot save {path}: this process may write files of at most "
                           f"{kilobytes * 1024:,} bytes (the file-size limit, ulimit -f), and the save did not fit")
    assert said.endswith(": raise the limit"), said
    assert "Saved" not in done.stdout and "Success" not in done.stdout + done.stderr
    assert blend_state(path, before) == "old"
    assert leftovers(tmp_path) == []


@pytest.mark.slow
def test_an_image_that_does_not_fit_is_not_left_and_the_limit_is_named(extension, tmp_path):
    """Under ``ulimit -f`` an image file that does not fit is not left behind (written beside,
    renamed only whole), and the error names the limit: OpenImageIO says "Write error"."""
    pixels = np.random.default_rng(0).random((256, 256, 4)).astype(np.float32)
    pixels[..., 3] = 1
    noise = scenes.image("Noise", pixels)
    plane = scenes.uv_plane("Plane")
    plane.data.materials.append(scenes.textured_material("Noisy", noise, interpolation="Closest"))
    scenes.sun()
    scenes.camera()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "noise.blend"), copy=True)
    command, env = launcher_command(extension, [str(tmp_path / "noise.blend"), "bake", "--model", "phong",
                                                "--target", "image", "--resolution", "1024", "--output", "//out/noise.tif"])
    line = "ulimit -f 100 && exec " + " ".join(f"'{part}'" for part in command)
    done = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                          check=False)
    assert done.returncode == 1, done.stdout + done.stderr
    assert done.stderr.strip().endswith("(this process may write files of at most 102,400 bytes: ulimit -f)")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == []


def test_a_read_only_file_system_is_named_as_such_not_as_a_file_mode(installed, tmp_path, monkeypatch):
    """On a read-only mount the file's own mode looks writable and chmod cannot help: the
    message said "make it writable (chmod u+w)" (a stranger's pass, a read-only bind mount).
    The mount is stood in for (statvfs's ST_RDONLY, access refused): CI cannot mount."""
    import os

    saving = installed("addon.cli.saving")
    target = tmp_path / "scene.blend"
    target.write_bytes(b"BLENDER")

    class ReadOnlyMount:
        f_flag = os.ST_RDONLY
        f_bavail, f_frsize = 1 << 30, 4096

    monkeypatch.setattr(saving.os, "statvfs", lambda path: ReadOnlyMount())
    monkeypatch.setattr(saving.os, "access", lambda path, mode: False)
    with pytest.raises(saving.SaveError, match="mounted read-only .* copy the file to a writable place"):
        saving.write(str(target), None)
    assert target.read_bytes() == b"BLENDER"
    monkeypatch.setattr(ReadOnlyMount, "f_flag", 0)
    with pytest.raises(saving.SaveError, match=r"the file is read-only: make it writable to save it \(chmod u\+w\)"):
        saving.write(str(target), None)
