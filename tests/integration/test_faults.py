"""Faults: the extension disabled and enabled again, settings across files, failures inside
the pipeline, undo of image bakes. Each case is a row of docs/faults.md."""

import importlib

import bpy
import numpy as np
import pytest

import scenes
from scenes import select_only

MODULE = "bl_ext.user_default.shading_models"
OUR_CLASSES = ("SHADING_MODELS_OT_bake", "SHADING_MODELS_OT_preview", "SHADING_MODELS_OT_export_image", "SHADING_MODELS_PT_sidebar")


def registered() -> set[str]:
    return {name for name in OUR_CLASSES if hasattr(bpy.types, name)}


def test_settings_survive_a_file_saved_and_reopened_with_the_extension_disabled(tmp_path):
    sphere = scenes.uv_sphere()
    material = scenes.material("Kept", ka=0.33, ks=0.11, shininess=77, specular_model="BLINN")
    sphere.data.materials.append(material)
    bpy.context.scene.shading_models.attenuation = (1.0, 0.25, 0.5)
    path = tmp_path / "settings.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    assert bpy.ops.preferences.addon_disable(module=MODULE) == {"FINISHED"}
    bpy.ops.wm.open_mainfile(filepath=str(path))
    bpy.ops.wm.save_mainfile()  # saved again while nothing knows the properties
    assert bpy.ops.preferences.addon_enable(module=MODULE) == {"FINISHED"}
    bpy.ops.wm.open_mainfile(filepath=str(path))
    kept = bpy.data.materials["Kept"].shading_models
    assert (round(kept.ka, 6), round(kept.ks, 6), kept.shininess, kept.specular_model) == (0.33, 0.11, 77.0, "BLINN")
    assert tuple(round(c, 6) for c in bpy.context.scene.shading_models.attenuation) == (1.0, 0.25, 0.5)


@pytest.fixture
def broken_shading(monkeypatch):
    """Make the installed pipeline's shading step fail, as a bug would."""
    for name in ("addon.bake", "addon.shading.models"):
        module = importlib.import_module(f"{MODULE}.{name}")
        if hasattr(module, "shade"):
            monkeypatch.setattr(module, "shade", lambda *a, **k: (_ for _ in ()).throw(ZeroDivisionError("injected")))
    models = importlib.import_module(f"{MODULE}.addon.shading.models")
    monkeypatch.setattr(models.SurfaceShader, "__call__", lambda *a, **k: (_ for _ in ()).throw(ZeroDivisionError("injected")))


def test_an_exception_inside_the_pipeline_is_reported_and_writes_nothing(broken_shading):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    existing = bpy.data.images.new("Phong", 64, 64, float_buffer=True)
    existing.pixels.foreach_set(np.full(64 * 64 * 4, 0.5, np.float32))
    for target in ("VERTEX_COLORS", "IMAGE"):
        with pytest.raises(RuntimeError, match="ZeroDivisionError: injected"):
            bpy.ops.shading_models.bake(model="PHONG", target=target, resolution=64)
    assert "Phong" not in sphere.data.color_attributes
    pixels = np.empty(64 * 64 * 4, np.float32)
    existing.pixels.foreach_get(pixels)
    assert np.all(pixels == 0.5), "the image was not half-written"


def test_blender_keeps_working_after_a_failed_bake(monkeypatch):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    models = importlib.import_module(f"{MODULE}.addon.shading.models")
    with monkeypatch.context() as patch:
        patch.setattr(models.SurfaceShader, "__call__", lambda *a, **k: 1 / 0)
        with pytest.raises(RuntimeError):
            bpy.ops.shading_models.bake(target="IMAGE", resolution=64)
    assert bpy.ops.shading_models.bake(target="IMAGE", resolution=64) == {"FINISHED"}


def test_undo_and_redo_of_an_image_bake_and_of_diffuse_from_base(undo):
    sphere = scenes.uv_sphere()
    material = scenes.material("Base")
    material.diffuse_color = (0.1, 0.2, 0.3, 1.0)
    if material.node_tree is not None:
        principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
        principled.inputs["Base Color"].default_value = (0.1, 0.2, 0.3, 1.0)
    sphere.data.materials.append(material)
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    undo.baseline()
    assert undo.call(bpy.ops.shading_models.bake, target="IMAGE", resolution=64) == {"FINISHED"}
    assert "Gouraud" in bpy.data.images
    assert undo.call(bpy.ops.shading_models.diffuse_from_base) == {"FINISHED"}
    assert round(bpy.data.materials["Base"].shading_models.diffuse_color[2], 6) == 0.3
    undo.undo()
    assert round(bpy.data.materials["Base"].shading_models.diffuse_color[2], 6) == 0.8
    undo.undo()
    assert "Gouraud" not in bpy.data.images
    undo.redo()
    assert "Gouraud" in bpy.data.images
