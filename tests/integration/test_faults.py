"""Faults: the extension disabled and enabled again, settings across files, failures inside
the pipeline, undo of image bakes. Each case is a row of docs/faults.md."""

import importlib

import bpy
import numpy as np
import pytest

import scenes
import state
from faults import fail_on_call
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
    models = importlib.import_module(f"{MODULE}.addon.shading.models")
    monkeypatch.setattr(models.Surface, "shade", lambda *a, **k: (_ for _ in ()).throw(ZeroDivisionError("injected")))


def test_an_exception_inside_the_pipeline_is_reported_and_writes_nothing(broken_shading):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    existing = bpy.data.images.new("Phong_Sphere", 64, 64, float_buffer=True)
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
        patch.setattr(models.GouraudShader, "__call__", lambda *a, **k: 1 / 0)
        with pytest.raises(RuntimeError):
            bpy.ops.shading_models.bake(target="IMAGE", resolution=64)
    assert bpy.ops.shading_models.bake(target="IMAGE", resolution=64) == {"FINISHED"}


def shiny_scene(tmp_path):
    """Two spheres with old bakes of their own: an attribute, an image and a file each could overwrite."""
    spheres = [scenes.uv_sphere(f"Sphere{i}", segments=64, rings=32, location=(3 * i, 0, 0)) for i in range(2)]
    scenes.sun()
    scenes.camera()
    for sphere in spheres:
        sphere.data.color_attributes.new("Phong", "BYTE_COLOR", "CORNER")  # a different type: replaced on bake
        sphere.data.color_attributes.new("Gouraud", "FLOAT_COLOR", "POINT")
    for name in ("Phong_Sphere0", "Phong_Sphere1"):
        image = bpy.data.images.new(name, 256, 256, float_buffer=True)
        image.pixels.foreach_set(np.full(256 * 256 * 4, 0.25, np.float32))
    (tmp_path / "old.txt").write_text("kept")
    select_only(*spheres)
    return spheres


@pytest.mark.parametrize("threads", [1, 0])
@pytest.mark.parametrize("n", [1, 3])
def test_a_fault_on_the_nth_chunk_of_an_image_bake_leaves_everything_as_it_was(monkeypatch, tmp_path, n, threads):
    """At 1024² each sphere's texels come in several chunks (2^18 candidates each). On
    several threads, chunks already started when the fault fires still run to their end."""
    shiny_scene(tmp_path)
    models = importlib.import_module(f"{MODULE}.addon.shading.models")
    injected = fail_on_call(n)(models.PhongShader.__call__)
    monkeypatch.setattr(models.PhongShader, "__call__", injected)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bpy.ops.shading_models.bake(
            model="PHONG", target="IMAGE", resolution=1024, filepath=str(tmp_path / "{object}.exr"), threads=threads
        )
    if threads == 1:
        assert injected.calls["count"] == n, "the fault fired on the chunk asked for"
    else:
        assert injected.calls["count"] >= n
    assert state.snapshot(tmp_path) == before


def test_a_fault_on_the_second_image_leaves_the_first_unwritten(monkeypatch, tmp_path):
    """Two objects, two images: the first is complete when the second fails."""
    shiny_scene(tmp_path)
    target = importlib.import_module(f"{MODULE}.addon.targets.image")
    injected = fail_on_call(2)(target.extend_margin)
    monkeypatch.setattr(target, "extend_margin", injected)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=256, filepath=str(tmp_path / "{object}.exr"))
    assert injected.calls["count"] == 2
    assert state.snapshot(tmp_path) == before


@pytest.mark.parametrize("name", ["Gouraud", "Phong", "New"])
def test_a_fault_while_writing_a_colour_attribute_leaves_the_mesh_as_it_was(monkeypatch, tmp_path, name):
    """Same type and domain (filled in place), another type (replaced), and a new attribute."""
    shiny_scene(tmp_path)
    write = importlib.import_module(f"{MODULE}.addon.blender.write")
    monkeypatch.setattr(write, "store_colors", fail_on_call(1)(write.store_colors))
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bpy.ops.shading_models.bake(model="GOURAUD", target="VERTEX_COLORS", name=name)
    assert state.snapshot(tmp_path) == before


def test_a_fault_while_writing_the_image_leaves_everything_as_it_was(monkeypatch, tmp_path):
    shiny_scene(tmp_path)
    images = importlib.import_module(f"{MODULE}.addon.blender.images")
    monkeypatch.setattr(images, "write_image", fail_on_call(1)(images.write_image))
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=256)
    assert state.snapshot(tmp_path) == before


def test_a_re_bake_into_its_own_image_copies_no_pixels_and_a_fault_still_leaves_it(monkeypatch, tmp_path):
    """The last image of a bake that saves no file is not copied before it is written (its
    one foreach_set is whole or not at all); a fault before that write leaves it and every
    other image as they were. With a file to save, or before the last image, the copy is made."""
    shiny_scene(tmp_path)
    images = importlib.import_module(f"{MODULE}.addon.blender.images")
    copies = []

    def counted(image):
        copies.append(image.name)
        return _read(image)

    monkeypatch.setattr(images, "read_pixels", counted)
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=256) == {"FINISHED"}
    assert copies == ["Phong_Sphere0"]  # of two existing images, the first only
    copies.clear()
    for sphere in bpy.data.objects:
        sphere.select_set(sphere.name == "Sphere1")
    write = images.write_image
    monkeypatch.setattr(images, "write_image", fail_on_call(1)(write))
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected"):
        bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=256)
    assert copies == [] and state.snapshot(tmp_path) == before
    monkeypatch.setattr(images, "write_image", write)
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=256,
                                       filepath=str(tmp_path / "{object}.exr")) == {"FINISHED"}
    assert copies == ["Phong_Sphere1"]


def _read(image) -> np.ndarray:
    buffer = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(buffer)
    return buffer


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
    assert "Gouraud_Sphere" in bpy.data.images
    assert undo.call(bpy.ops.shading_models.diffuse_from_base) == {"FINISHED"}
    assert round(bpy.data.materials["Base"].shading_models.diffuse_color[2], 6) == 0.3
    undo.undo()
    assert round(bpy.data.materials["Base"].shading_models.diffuse_color[2], 6) == 0.8
    undo.undo()
    assert "Gouraud_Sphere" not in bpy.data.images
    undo.redo()
    assert "Gouraud_Sphere" in bpy.data.images


def test_any_exception_in_the_modal_bake_ends_the_timer_progress_and_edit_mode(capfd):
    """The UI's modal handler, driven with a timer event (the bpy module has a window, but
    runs as background, so invoke() takes the direct path): whatever the steps raise, the
    timer is removed, the progress ended, edit mode restored, and the error reported."""
    sphere = scenes.uv_sphere()
    select_only(sphere)
    operator = bpy.types.SHADING_MODELS_OT_bake
    context = bpy.context

    def steps():
        raise KeyError("injected")
        yield 0.0

    reports = []
    fake = type("Modal", (), {})()
    fake.target, fake._was_edit, fake._options = "IMAGE", True, None
    fake._steps = steps()
    fake._timer = context.window_manager.event_timer_add(10.0, window=context.window)
    fake.report = lambda level, message: reports.append((level, message))
    ended = []
    fake._end_modal = lambda ctx: (ended.append(True), operator._end_modal(fake, ctx))
    fake._restore_mode = lambda: operator._restore_mode(fake)
    result = operator.modal(fake, context, type("Event", (), {"type": "TIMER"})())
    assert result == {"CANCELLED"}
    assert reports == [({"ERROR"}, "Bake failed: KeyError: 'injected'")]
    assert ended == [True], "the timer and the progress bar are ended (the operator's own _end_modal)"
    assert context.mode == "EDIT_MESH", "edit mode is restored"
    bpy.ops.object.mode_set(mode="OBJECT")
