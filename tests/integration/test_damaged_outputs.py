"""A bake's own output, damaged after ``--save`` (deleted, truncated, corrupted), is written
again by the bake that owns it (issue 26, item 5): each re-run of the same command used to
fail with "reads a file that cannot be loaded … bake into another name".

The command line runs in subprocesses (``bin/shading-models``, the built zip); the file it
saved is read back here. An image whose damaged file is not the one the bake writes is
still refused, and a failure while rewriting leaves the image and the damaged file as they
were.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import scenes
import state
from scenes import select_only

LAUNCHER = Path(__file__).resolve().parents[2] / "bin" / "shading-models"
MODULE = "bl_ext.user_default.shading_models"


def shading_models(extension, folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "SHADING_MODELS_ZIP": str(extension.zip_path), "SHADING_MODELS_PYTHON": sys.executable}
    return subprocess.run([sys.executable, str(LAUNCHER), *args], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=300, check=False)


def scene(path: Path) -> Path:
    sphere = scenes.uv_sphere("Sphere", segments=16, rings=8)
    sphere.data.materials.append(scenes.material("Clay", ka=0.1, kd=0.7, ks=0.3, shininess=16))
    scenes.sun((0.3, -0.4, 1.0))
    scenes.camera()
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


DAMAGE = {
    "deleted": lambda path: path.unlink(),
    "truncated": lambda path: path.write_bytes(path.read_bytes()[:100]),
    "corrupted": lambda path: path.write_bytes(np.random.default_rng(1).bytes(3000)),
}


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize(("damage", "extension_name"), [*((d, ".png") for d in DAMAGE), ("truncated", ".exr")])
def test_a_damaged_output_is_written_again_by_the_bake_that_owns_it(tmp_path, extension, damage, extension_name):
    blend = scene(tmp_path / "scene.blend")
    bake = ["bake", "--model", "phong", "--target", "image", "--resolution", "64",
            "--output", f"//bakes/{{object}}{extension_name}", "--save"]
    first = shading_models(extension, tmp_path, str(blend), *bake)
    assert first.returncode == 0, first.stdout + first.stderr
    output = tmp_path / "bakes" / f"Sphere{extension_name}"
    files = importlib.import_module(f"{MODULE}.addon.blender.files")
    good, good_pixels = digest(output), files.read_pixels(output)
    DAMAGE[damage](output)
    again = shading_models(extension, tmp_path, str(blend), *bake)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "which cannot be loaded (deleted or damaged): the bake writes it anew" in again.stdout
    np.testing.assert_array_equal(files.read_pixels(output), good_pixels, "the same bake, the same pixels")
    if extension_name == ".png":  # an EXR holds the time it was written (its DateTime attribute)
        assert digest(output) == good, "the same bake, the same file"
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    image = bpy.data.images["Phong_Sphere"]
    assert image.source == "FILE" and len(image.pixels) == 64 * 64 * 4, "the saved .blend reads the file again"


def test_a_damaged_file_the_bake_does_not_write_is_left_alone(tmp_path):
    """An image whose file cannot be loaded and that the bake saves elsewhere reads the bake's
    file afterwards, and the damaged file is not touched; without a file to save to, the
    bake is refused (it would be packed over a link the artist may mean to fix)."""
    blend = scene(tmp_path / "scene.blend")
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    elsewhere = tmp_path / "textures" / "painted.png"
    elsewhere.parent.mkdir()
    elsewhere.write_bytes(b"not a png")
    image = bpy.data.images.load(str(elsewhere))
    image.name = "Phong_Sphere"
    select_only(bpy.data.objects["Sphere"])
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="reads a file that cannot be loaded .*: fix its file path, or bake into another"):
        bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=64)
    assert state.snapshot(tmp_path) == before
    output = tmp_path / "bakes" / "Sphere.png"
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=64, filepath=str(output)) == {"FINISHED"}
    assert elsewhere.read_bytes() == b"not a png"
    assert bpy.path.abspath(image.filepath_raw) == str(output) and len(image.pixels) == 64 * 64 * 4


def test_a_failure_while_rewriting_a_damaged_output_leaves_it_as_it_was(tmp_path, monkeypatch):
    blend = scene(tmp_path / "scene.blend")
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    select_only(bpy.data.objects["Sphere"])
    output = tmp_path / "bakes" / "Sphere.png"
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=64, filepath="//bakes/Sphere.png",
                                       name="Phong_Sphere") == {"FINISHED"}
    DAMAGE["truncated"](output)
    bpy.data.images["Phong_Sphere"].reload()
    files = importlib.import_module(f"{MODULE}.addon.blender.files")

    def fails(*args, **kwargs):
        raise OSError("injected: the disk is full")

    monkeypatch.setattr(files, "save_pixels", fails)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=64, filepath="//bakes/Sphere.png",
                                    name="Phong_Sphere")
    assert state.snapshot(tmp_path) == before
    image = bpy.data.images["Phong_Sphere"]
    assert (image.source, image.filepath_raw) == ("FILE", "//bakes/Sphere.png")
