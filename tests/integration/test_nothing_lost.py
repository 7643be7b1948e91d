"""Nothing lost on real files: every kind of existing image, saved and reopened; failures
after the image was prepared; materials, shared meshes, names and paths. Each case is a
row of docs/faults.md ("Real files")."""

from __future__ import annotations

import hashlib
import importlib

import bpy
import numpy as np
import pytest

import artist
import scenes
import state
from fresh import in_fresh_process
from scenes import select_only

MODULE = "bl_ext.user_default.shading_models"
SIZE = 32


def pixels(image) -> np.ndarray:
    buffer = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(buffer)
    return buffer.reshape(-1, 4)


def quad(name="Quad"):
    """A 2×2 quad facing +z whose UVs fill the unit square, under a sun, with a camera."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    scenes.sun((0.3, -0.2, 1.0))
    scenes.camera((0, -3, 4))
    select_only(obj)
    return obj


def grey_png(path, value=0.5, size=SIZE):
    """An 8-bit PNG texture on disk, as an artist's file would be."""
    image = bpy.data.images.new("writer", size, size)
    image.pixels.foreach_set(np.full(size * size * 4, value, np.float32))
    image.filepath_raw, image.file_format = str(path), "PNG"
    image.save()
    bpy.data.images.remove(image)
    return path


def grey_png16(path, value=0.5, size=SIZE):
    """A 16-bit PNG texture on disk (Blender reads it into a float buffer, colour space sRGB)."""
    image = bpy.data.images.new("writer", size, size, float_buffer=True)
    image.pixels.foreach_set(np.full(size * size * 4, value, np.float32))
    settings = bpy.context.scene.render.image_settings
    settings.file_format, settings.color_depth = "PNG", "16"
    image.save_render(str(path), scene=bpy.context.scene)
    bpy.data.images.remove(image)
    return path


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def reopen(tmp_path, name="scene.blend"):
    path = tmp_path / name
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))


def reference_bake(tmp_path, **options) -> np.ndarray:
    """The bake's linear texels in a fresh float image, for comparing what others stored."""
    assert bpy.ops.shading_models.bake(target="IMAGE", name="Reference", resolution=SIZE, **options) == {"FINISHED"}
    reference = pixels(bpy.data.images["Reference"]).copy()
    bpy.data.images.remove(bpy.data.images["Reference"])
    return reference


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB decoding formula, written out (IEC 61966-2-1)."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


@pytest.mark.parametrize("kind", ["generated float", "generated 8-bit", "file 8-bit", "packed 8-bit", "file 16-bit"])
def test_a_bake_without_a_file_survives_saving_and_reopening(tmp_path, kind):
    """A 16-bit PNG is a float buffer marked sRGB: packed as OpenEXR of linear values, it
    reopened decoded twice (a stranger's pass: mean 0.368 → 0.161) until packing marked it
    linear."""
    quad()
    reference = reference_bake(tmp_path)
    texture = None
    if kind.startswith("generated"):
        bpy.data.images.new("Target", SIZE, SIZE, float_buffer=kind.endswith("float")).use_fake_user = True
    else:
        texture = grey_png16(tmp_path / "albedo16.png") if kind.endswith("16-bit") else grey_png(tmp_path / "albedo.png")
        image = bpy.data.images.load(str(texture))
        image.name, image.use_fake_user = "Target", True
        if kind.startswith("packed"):
            image.pack()
    before = digest(texture) if texture else None
    assert bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE) == {"FINISHED"}
    reopen(tmp_path)
    image = bpy.data.images["Target"]
    eight_bit = "8-bit" in kind
    assert image.is_float == (not eight_bit), "an existing image keeps its depth"
    got = pixels(image)
    if eight_bit:
        np.testing.assert_allclose(srgb_to_linear(got[:, :3]), reference[:, :3], atol=0.01)
    else:
        np.testing.assert_array_equal(got, reference)
    if texture:
        assert digest(texture) == before, "the user's texture file is never overwritten unasked"


def test_a_bake_new_image_nobody_uses_yet_survives_saving(tmp_path):
    quad()
    assert bpy.ops.shading_models.bake(target="IMAGE", resolution=SIZE) == {"FINISHED"}
    baked = pixels(bpy.data.images["Gouraud_Quad"]).copy()
    reopen(tmp_path)
    np.testing.assert_array_equal(pixels(bpy.data.images["Gouraud_Quad"]), baked)


def test_a_packed_image_baked_to_a_file_shows_and_keeps_the_bake(tmp_path):
    quad()
    reference = reference_bake(tmp_path)
    image = bpy.data.images.load(str(grey_png(tmp_path / "albedo.png")))
    image.name, image.use_fake_user = "Target", True
    image.pack()
    out = tmp_path / "bake.png"
    assert bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE, filepath=str(out)) == {"FINISHED"}
    shown = srgb_to_linear(pixels(bpy.data.images["Target"])[:, :3])
    np.testing.assert_allclose(shown, reference[:, :3], atol=0.01, err_msg="the image shows the bake, not its old packed pixels")
    reopen(tmp_path)
    image = bpy.data.images["Target"]
    assert image.packed_file is not None
    np.testing.assert_allclose(srgb_to_linear(pixels(image)[:, :3]), reference[:, :3], atol=0.01)


def test_a_float_bake_into_an_8_bit_texture_fits_it_and_says_so(tmp_path, capfd):
    quad()
    texture = grey_png(tmp_path / "albedo.png")
    image = bpy.data.images.load(str(texture))
    image.name = "Target"
    before = digest(texture)
    assert bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE, float_image=True) == {"FINISHED"}
    assert "is an 8-bit image: baked at its depth" in capfd.readouterr().out
    image = bpy.data.images["Target"]
    assert (image.is_float, image.source, bpy.path.abspath(image.filepath)) == (False, "FILE", str(texture))
    assert digest(texture) == before


def test_an_image_whose_file_is_missing_is_refused_and_left_alone(tmp_path):
    quad()
    texture = grey_png(tmp_path / "gone.png")
    image = bpy.data.images.load(str(texture))
    image.name = "Target"
    texture.unlink()
    image.reload()
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="reads a file that cannot be loaded"):
        bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE)
    assert state.snapshot(tmp_path) == before


def test_a_failure_after_the_image_was_resized_puts_it_back(monkeypatch, tmp_path):
    quad()
    image = bpy.data.images.new("Target", 16, 8, float_buffer=True)
    image.pixels.foreach_set(np.linspace(0, 1, 16 * 8 * 4, dtype=np.float32))
    images = importlib.import_module(f"{MODULE}.addon.blender.images")

    def out_of_memory(*_args):
        raise MemoryError("injected after the resize")

    monkeypatch.setattr(images, "write_image", out_of_memory)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="injected after the resize"):
        bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE)
    assert state.snapshot(tmp_path) == before


# --- materials -------------------------------------------------------------------------


def test_the_preview_material_keeps_an_object_linked_material_alive_and_gives_it_back(tmp_path):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    mesh_material = scenes.material("OnMesh", kd=0.1)
    own = scenes.material("OnObject", kd=0.9, diffuse_color=(0.9, 0.2, 0.1))
    sphere.data.materials.append(mesh_material)
    sphere.material_slots[0].link = "OBJECT"
    sphere.material_slots[0].material = own
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    plain = scenes.colors(sphere.data, "Gouraud").copy()
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    reopen(tmp_path)
    sphere = bpy.data.objects["Sphere"]
    assert "OnObject" in bpy.data.materials, "the user's object material survives saving"
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    np.testing.assert_array_equal(scenes.colors(sphere.data, "Gouraud"), plain, "later bakes still read the object's material")
    assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
    slot = sphere.material_slots[0]
    assert (slot.link, slot.material.name, sphere.data.materials[0].name) == ("OBJECT", "OnObject", "OnMesh")


def test_removing_the_preview_from_a_mesh_without_materials_leaves_no_slot():
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    before = state.snapshot()
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True, name="X") == {"FINISHED"}
    assert len(sphere.material_slots) == 1
    assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
    assert len(sphere.material_slots) == 0 and "shading_models_slots" not in sphere
    after = state.snapshot()
    assert after["objects"] == before["objects"]
    assert after["meshes"]["Sphere"][3] == before["meshes"]["Sphere"][3], "the mesh's material list is as it was"


# --- meshes and names ---------------------------------------------------------------------


@pytest.mark.parametrize("operator", ["bake", "recompute_normals"])
def test_objects_sharing_a_mesh_are_refused_by_name(operator):
    first = scenes.uv_sphere("First")
    second = bpy.data.objects.new("Second", first.data)  # Alt+D
    second.location = (3, 0, 0)
    bpy.context.scene.collection.objects.link(second)
    scenes.sun()
    scenes.camera()
    select_only(first, second)
    before = state.snapshot()
    with pytest.raises(RuntimeError, match="'First', 'Second' share the mesh 'Sphere'.*Make Single User"):
        getattr(bpy.ops.shading_models, operator)()
    assert state.snapshot() == before


def test_a_bake_of_one_of_two_objects_sharing_a_mesh_says_the_other_shows_it_too(capfd):
    """The attribute lives on the mesh, so the other object (Alt+D) shows the baked object's
    lighting: allowed (the user asked for it), and the report names the other object."""
    first = scenes.uv_sphere("First")
    second = bpy.data.objects.new("Second", first.data)
    second.location = (3, 0, 0)
    bpy.context.scene.collection.objects.link(second)
    alone = scenes.uv_sphere("Alone")
    alone.location = (-3, 0, 0)
    scenes.sun()
    scenes.camera()
    select_only(first)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Lit") == {"FINISHED"}
    out = capfd.readouterr().out
    assert "'First' shares its mesh 'Sphere' with 'Second': 'Lit' is written to the mesh, so it shows" in out
    assert second.data.color_attributes.get("Lit") is not None
    select_only(alone)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Lit", split_terms=True) == {"FINISHED"}
    assert "shares its mesh" not in capfd.readouterr().out, "a mesh of one user: no such note"
    select_only(first)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Lit", split_terms=True) == {"FINISHED"}
    assert "'Lit Ambient', 'Lit Diffuse', 'Lit Specular' are written to the mesh" in capfd.readouterr().out


def test_a_vertex_at_nan_is_refused_naming_the_object_and_the_count():
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    sphere.data.vertices[3].co = (float("nan"), 0, 0)
    sphere.data.vertices[7].co = (0, float("nan"), 0)  # (an infinity is stored as FLT_MAX: finite)
    select_only(sphere)
    before = state.snapshot()
    for target in ("VERTEX_COLORS", "IMAGE"):
        with pytest.raises(RuntimeError, match="'Sphere' has 2 vertex positions that are not a finite number"):
            bpy.ops.shading_models.bake(target=target, resolution=64)
    assert state.snapshot() == before


@pytest.mark.parametrize("name, message", [("x" * 68, "68 bytes long"), ("é" * 34, "68 bytes long")])
def test_attribute_names_past_blenders_limits_are_refused_before_anything_is_created(name, message):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    before = state.snapshot()
    for _ in range(2):  # a retry leaves nothing behind either
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.shading_models.bake(name=name)
    assert state.snapshot() == before
    assert bpy.ops.shading_models.bake(name="x" * 67) == {"FINISHED"}, "67 bytes is Blender's limit and allowed"


def test_when_one_object_fails_no_object_is_written():
    good = scenes.uv_sphere("Good")
    bad = scenes.uv_sphere("Bad", location=(3, 0, 0))
    bad.modifiers.new("Subdivision", "SUBSURF")
    scenes.sun()
    scenes.camera()
    select_only(good, bad)
    before = state.snapshot()
    with pytest.raises(RuntimeError, match="'Bad' changes its topology"):
        bpy.ops.shading_models.bake()
    assert state.snapshot() == before


def test_a_name_with_a_nul_is_refused_by_the_python_api():
    """Through bpy.ops the string property already ends at the NUL (RNA cuts it, measured):
    the pipeline's own check is what protects scripts that call it directly."""
    sphere = scenes.uv_sphere()
    sphere.data.color_attributes.new("a", "FLOAT_COLOR", "POINT")
    scenes.sun()
    scenes.camera()
    surface = importlib.import_module(f"{MODULE}.addon.surface")
    attribute = importlib.import_module(f"{MODULE}.addon.targets.attribute")
    base = importlib.import_module(f"{MODULE}.addon.targets.base")
    before = state.snapshot()
    bake = base.run(attribute.TARGET, surface.gather(bpy.context, [sphere]), attribute.AttributeOptions(name="a\0b"))
    assert bake.results == [] and "NUL" in bake.failures[0]
    assert state.snapshot() == before


# --- paths ------------------------------------------------------------------------------


def test_object_names_cannot_lead_the_file_out_of_its_folder(tmp_path):
    obj = quad()
    obj.name = "../escaped"
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
    (tmp_path / "escaped.png").write_bytes(b"a file of the user's")
    assert bpy.ops.shading_models.bake(target="IMAGE", resolution=SIZE, filepath="//out/{object}_{blend}.png") == {"FINISHED"}
    assert (tmp_path / "escaped.png").read_bytes() == b"a file of the user's"
    written = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert written == [".._escaped_scene.png"], "separators in names are replaced; {blend} is the .blend's name"


def test_a_missing_folder_is_created_and_said_and_an_unsaved_file_says_save_first(tmp_path, capfd):
    quad()
    with pytest.raises(RuntimeError, match="not saved yet: save it first"):
        bpy.ops.shading_models.bake(target="IMAGE", resolution=SIZE, filepath="//bakes/x.png")
    target = tmp_path / "new" / "bakes" / "x.png"
    assert bpy.ops.shading_models.bake(target="IMAGE", resolution=SIZE, filepath=str(target)) == {"FINISHED"}
    assert f"Created folder {target.parent}" in capfd.readouterr().out
    assert target.is_file()


# --- found by trying the add-on on artists' files -----------------------------------------


def test_remove_preview_leaves_slots_the_user_changed_and_never_writes_the_mesh():
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    red, green, blue, own = (scenes.material(n) for n in ("Red", "Green", "Blue", "ObjOnly"))
    for material in (red, green, blue, None):
        sphere.data.materials.append(material)
    sphere.material_slots[1].link = "OBJECT"
    sphere.material_slots[1].material = own
    select_only(sphere)
    assert bpy.ops.shading_models.bake(preview_material=True) == {"FINISHED"}
    sphere.material_slots[2].link = "DATA"  # to edit the mesh material's ka, kd, ks
    added = scenes.material("AddedLater")
    sphere.data.materials.append(added)
    assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
    assert [m and m.name for m in sphere.data.materials] == ["Red", "Green", "Blue", None, "AddedLater"]
    assert [(s.link, s.material and s.material.name) for s in sphere.material_slots] == [
        ("DATA", "Red"), ("OBJECT", "ObjOnly"), ("DATA", "Blue"), ("DATA", None), ("DATA", "AddedLater"),
    ]


def test_two_objects_baked_one_after_the_other_keep_their_own_images():
    first, second = scenes.uv_sphere("First"), scenes.uv_sphere("Second", location=(3, 0, 0))
    scenes.sun()
    scenes.camera()
    for obj in (first, second):
        select_only(obj)
        assert bpy.ops.shading_models.bake(target="IMAGE", model="PHONG", resolution=SIZE, preview_material=True) == {"FINISHED"}
    assert {"Phong_First", "Phong_Second"} <= set(bpy.data.images.keys())
    assert first.material_slots[0].material.name == "Shading Models Preview: Phong_First"


def test_objects_whose_names_fill_one_file_are_refused(tmp_path):
    one, other = scenes.uv_sphere("a/b"), scenes.uv_sphere("a_b", location=(3, 0, 0))
    scenes.sun()
    scenes.camera()
    select_only(one, other)
    before = state.snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="would both be saved as .*a_b.png"):
        bpy.ops.shading_models.bake(target="IMAGE", resolution=SIZE, filepath=str(tmp_path / "{object}.png"))
    assert state.snapshot(tmp_path) == before


def test_a_placeholder_typo_is_an_error_not_a_file_name(tmp_path):
    quad()
    with pytest.raises(RuntimeError, match=r"\{Object\}, \{modle\} is no placeholder"):
        bpy.ops.shading_models.bake(target="IMAGE", resolution=SIZE, filepath=str(tmp_path / "{Object}_{modle}.png"))
    assert list(tmp_path.iterdir()) == []


def test_overlapping_uvs_of_a_mirror_modifier_are_said(capfd):
    sphere = scenes.uv_sphere()
    sphere.modifiers.new("Mirror", "MIRROR")
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    assert bpy.ops.shading_models.bake(target="IMAGE", resolution=64) == {"FINISHED"}
    assert "covered by more than one triangle (overlapping UVs" in capfd.readouterr().out


def test_no_material_and_no_camera_names_the_default_material():
    sphere = scenes.uv_sphere()
    scenes.sun()
    select_only(sphere)
    with pytest.raises(RuntimeError, match=r"has no material, so it uses the default material \(ks 0.5\)"):
        bpy.ops.shading_models.bake()


def test_baking_into_an_existing_image_says_undo_will_not_restore_it(capfd):
    quad()
    bpy.data.images.new("Target", SIZE, SIZE, float_buffer=True)
    assert bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE) == {"FINISHED"}
    assert "Undo will not bring back the previous pixels of 'Target'" in capfd.readouterr().out


@pytest.mark.parametrize("alpha", [False, True])
def test_an_image_without_alpha_says_its_empty_texels_reopen_opaque(tmp_path, capfd, alpha):
    """Blender packs an image at its own channels: an RGB image (a texture painted or loaded
    without alpha) reopens with alpha 1 where the bake left alpha 0, and the bake says so;
    its colours come back as baked. An RGBA one keeps its alpha, and nothing is said."""
    quad().data.uv_layers["UVMap"].data.foreach_set("uv", [0, 0, 0.5, 0, 0.5, 0.5, 0, 0.5])  # a quarter
    bpy.data.images.new("Target", SIZE, SIZE, alpha=alpha)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(target="IMAGE", name="Target", resolution=SIZE, margin=0) == {"FINISHED"}
    said = "has no alpha channel: the texels the bake leaves empty (alpha 0) read back opaque" in capfd.readouterr().out
    assert said == (not alpha)
    baked = pixels(bpy.data.images["Target"])
    empty = baked[:, 3] == 0.0
    assert 0 < empty.sum() < len(empty)
    reopen(tmp_path)
    again = pixels(bpy.data.images["Target"])
    np.testing.assert_allclose(again[:, :3], baked[:, :3], atol=0.5 / 255)  # 8-bit, packed as PNG
    np.testing.assert_array_equal(again[empty, 3], 0.0 if alpha else 1.0)


def test_messages_about_images_say_what_is_true_of_them(tmp_path, capfd):
    """A packed generated image has no file to speak of; an 8-bit image baked with a float
    EXR file reads that file back as float, so no 8-bit cost is reported; a folder that
    cannot be created is said as the other path errors are."""
    ball = scenes.uv_sphere(segments=8, rings=4)
    scenes.sun()
    scenes.camera()
    select_only(ball)
    packed = bpy.data.images.new("Packed", 64, 64)
    packed.pack()
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(target="IMAGE", model="FLAT", name="Packed", resolution=64) == {"FINISHED"}
    assert "reads a file" not in capfd.readouterr().out
    bpy.data.images.new("Bytes", 64, 64)
    assert bpy.ops.shading_models.bake(
        target="IMAGE", model="FLAT", name="Bytes", resolution=64, filepath=str(tmp_path / "bytes.exr")
    ) == {"FINISHED"}
    out = capfd.readouterr().out
    assert "in 8 bits" not in out and bpy.data.images["Bytes"].is_float
    with pytest.raises(RuntimeError, match=r"Cannot save /proc/shading-models-none/x\.png: cannot create the folder"):
        bpy.ops.shading_models.bake(
            target="IMAGE", model="FLAT", name="Bytes", resolution=64, filepath="/proc/shading-models-none/x.png"
        )


# --- Nothing lost III: artists' files, saved and reopened in a fresh process --------------


def test_a_library_override_mesh_is_refused_naming_the_fix_and_the_fix_keeps_the_bake(tmp_path, extension):
    """Blender saves no geometry edits on a library-override mesh (a colour attribute and
    custom normals written there were gone after save and reopen, while the bake said
    FINISHED): bake and Recompute Normals refuse it, naming the object, the mesh and Make
    Local, and write nothing; an override material refuses the material operators, whose
    settings would be lost too. Following the advice, the bake and the normals survive a
    save and a fresh process."""
    library = artist.character_library(tmp_path / "character.blend")
    shot = artist.override_shot(tmp_path / "shot.blend", library, editable_material=True)
    bpy.ops.wm.open_mainfile(filepath=str(shot))
    body = artist.local_object("Body")
    assert body.data.override_library is not None and body.data.library is None, "an editable override mesh"
    select_only(body)
    before = state.snapshot(tmp_path)
    advice = r"The mesh 'Sphere' of 'Body' is a library override.*Make Local → Selected Objects and Data"
    with pytest.raises(RuntimeError, match=advice):
        bpy.ops.shading_models.bake(model="GOURAUD")
    with pytest.raises(RuntimeError, match=advice):
        bpy.ops.shading_models.recompute_normals()
    assert state.snapshot(tmp_path) == before
    bpy.context.view_layer.objects.active = body
    assert not bpy.ops.shading_models.diffuse_from_base.poll(), "an override material keeps none of the add-on's settings"

    assert bpy.ops.object.make_local(type="SELECT_OBDATA") == {"FINISHED"}  # the advice
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    assert bpy.ops.shading_models.recompute_normals() == {"FINISHED"}
    baked = scenes.colors(body.data, "Gouraud").tolist()
    bpy.ops.wm.save_as_mainfile(filepath=str(shot))
    reopened = in_fresh_process(extension, shot, """
        body = next(o for o in bpy.data.objects if o.name == "Body" and o.library is None)
        attribute = body.data.color_attributes.get("Gouraud")
        colors = np.empty(len(attribute.data) * 4, np.float32) if attribute else None
        if attribute:
            attribute.data.foreach_get("color", colors)
        result({"colors": colors.reshape(-1, 4).tolist() if attribute else None, "normals": body.data.has_custom_normals})
    """)
    assert reopened["normals"], "the custom normals were saved"
    assert reopened["colors"] == baked, "the bake was saved"


@pytest.mark.parametrize("edit", artist.SLOT_EDITS)
def test_slot_edits_under_the_preview_cannot_misplace_or_drop_a_slots_material(tmp_path, extension, edit):
    """The slots of a head with object-only materials are edited while the preview shows
    (a fresh process, as the next day): Remove Preview Material gives every face the
    material it would show had the same edit been made without the preview, and after
    saving and reopening every material is still there: the one whose slot was deleted
    is kept with a fake user and said. Before, the stash by slot index gave the body's
    faces the eyes' material and dropped 'Body' on save."""
    blend = artist.head_with_object_linked_slots(tmp_path / "head.blend")
    namespace = {"bpy": bpy, "np": np}
    exec(artist.SHOWN, namespace)
    head = artist.select_head()
    exec(artist.SLOT_EDITS[edit], {"bpy": bpy, "head": head})
    expected = namespace["shown"](head)

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    artist.select_head()
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    got = in_fresh_process(extension, blend, artist.SHOWN + """
head = bpy.data.objects["Head"]
select_only(head)
""" + artist.SLOT_EDITS[edit] + """
import io, contextlib
assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
after = shown(head)
bpy.ops.wm.save_as_mainfile(filepath=values["blend"])
bpy.ops.wm.open_mainfile(filepath=values["blend"])
after["kept"] = sorted(m.name for m in bpy.data.materials)
after["fake"] = sorted(m.name for m in bpy.data.materials if m.use_fake_user)
result(after)
""")
    assert got["faces"] == expected["faces"], "each face shows the material it would without the preview"
    assert [name for _, name in got["slots"]] == [name for _, name in expected["slots"]]
    # A slot added under the preview copies the object link of the slot it was added after,
    # so 'Spare' assigned to it lands on the object: the artist's doing, left as made.
    links = [[link for link, name in slots if name != "Spare"] for slots in (got["slots"], expected["slots"])]
    assert links[0] == links[1], "every slot that was there gets its link back"
    assert {"Skin", "Body", "Eyes", "Teeth", "Spare"} <= set(got["kept"]), "no material of the artist's is lost on save"
    assert not any(name.startswith("Shading Models Preview (") for name in got["kept"]), "the slots' preview copies are gone"
    if edit == "delete the Body slot":
        assert "Body" in got["fake"]


def test_a_preview_made_by_the_first_version_is_still_removed_by_slot_index():
    """Add-on 0.1.0 kept what each slot showed on the object, by slot index (the stash
    this replaces): such a file's preview still reads and is still given back."""
    sphere = scenes.uv_sphere()
    flat = {"ka": 1.0, "kd": 0.0, "ks": 0.0}  # under ambient 1 the bake is Od itself
    mesh_material = scenes.material("OnMesh", diffuse_color=(0.2, 0.2, 0.2), **flat)
    own = scenes.material("OnObject", diffuse_color=(0.9, 0.9, 0.9), **flat)
    for _ in range(2):
        sphere.data.materials.append(mesh_material)
    select_only(sphere)
    scenes.sun()
    scenes.camera()
    preview = bpy.data.materials.new("Shading Models Preview")
    preview["shading_models_preview"] = True
    for slot in sphere.material_slots:
        slot.link, slot.material = "OBJECT", preview
    sphere["shading_models_slots"] = {"links": "DATA,OBJECT", "added": 0, "1": own}  # as 0.1.0 wrote it
    sphere.data.polygons[0].material_index = 1
    bpy.context.scene.shading_models.ambient_color, bpy.context.scene.shading_models.ambient_intensity = (1, 1, 1), 1.0
    assert bpy.ops.shading_models.bake(model="FLAT") == {"FINISHED"}
    corners = scenes.colors(sphere.data, "Flat")[:, 0]
    first = sphere.data.polygons[0]
    np.testing.assert_allclose(corners[first.loop_start: first.loop_start + first.loop_total], 0.9, rtol=1e-6)
    np.testing.assert_allclose(corners[first.loop_start + first.loop_total:], 0.2, rtol=1e-6)  # read through the old stash
    assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
    assert [(s.link, s.material.name) for s in sphere.material_slots] == [("DATA", "OnMesh"), ("OBJECT", "OnObject")]
    assert "shading_models_slots" not in sphere


# Each operator in turn on the reopened file (a fresh process): what changed, as the
# "kind:owner:name" keys of artist.EVERYTHING whose digest differs, appeared or went.
EVERY_OPERATOR = artist.EVERYTHING + """
changed = {}
for label, (names, call) in values["operators"].items():
    assert bpy.ops.wm.open_mainfile(filepath=values["blend"]) == {"FINISHED"}
    select_only(*(bpy.data.objects[name] for name in names))
    before = everything()
    for line in call:
        assert eval(line, {"bpy": bpy, "folder": values["folder"]}) == {"FINISHED"}, (label, line)
    after = everything()
    changed[label] = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
result(changed)
"""


def test_no_operator_writes_what_it_was_not_asked_to(tmp_path, extension):
    """Every operator on an artist's file (a textured hero with an old bake and sharp edges,
    a packed-texture prop nobody selected, a texture file, an earlier bake's file), reopened
    in a fresh process: the attributes, images and files it was not asked to write stay
    byte-identical. Recompute Normals added a ``sharp_edge`` attribute (all False, Blender's
    setter does it) to every mesh it gave normals; that is removed again now."""
    paint = scenes.image("Paint", scenes.pattern(16, 16, 2), "FILE", tmp_path)
    crate_paint = scenes.image("Crate Paint", scenes.pattern(8, 8, 3), "PACKED")
    hero = scenes.uv_sphere("Hero", segments=16, rings=8)
    hero.data.materials.append(scenes.textured_material("Skin", paint, ka=0.2, kd=0.7, ks=0.2))
    hero.data.color_attributes.new("Old Bake", "BYTE_COLOR", "CORNER")
    edgy = scenes.uv_sphere("Edgy", segments=12, rings=6, location=(0, 3, 0))
    sharp = edgy.data.attributes.new("sharp_edge", "BOOLEAN", "EDGE")
    sharp.data.foreach_set("value", np.arange(len(sharp.data)) % 3 == 0)
    crate = scenes.uv_sphere("Crate", segments=12, rings=6, location=(3, 0, 0))
    crate.data.materials.append(scenes.textured_material("Wood", crate_paint, ka=0.2, kd=0.7, ks=0.2))
    crate.data.color_attributes.new("Gouraud", "FLOAT_COLOR", "POINT")
    (tmp_path / "bakes").mkdir()
    (tmp_path / "bakes" / "earlier.png").write_bytes((tmp_path / "Paint.png").read_bytes())
    scenes.sun()
    scenes.camera()
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bake = "bpy.ops.shading_models.bake("
    operators = {
        "bake colours": (["Hero"], [bake + "model='GOURAUD')"]),
        "bake colours, preview and remove it": (["Hero"], [bake + "model='FLAT', preview_material=True)",
                                                         "bpy.ops.shading_models.remove_preview()"]),
        "bake an image to a file": (["Hero"], [bake + "model='PHONG', target='IMAGE', resolution=64, "
                                                      "filepath=folder + '/bakes/hero.png')"]),
        "recompute normals": (["Hero", "Edgy"], ["bpy.ops.shading_models.recompute_normals()"]),
        "diffuse from base, specular from principled": (["Hero"], ["bpy.ops.shading_models.diffuse_from_base()",
                                                                  "bpy.ops.shading_models.specular_from_principled()"]),
        "preview the models": (["Hero"], ["bpy.ops.shading_models.preview(resolution=64)"]),
        "export an image": (["Hero"], ["bpy.ops.shading_models.export_image(image='Paint', "
                                       "filepath=folder + '/bakes/paint.tif', format='TIFF')"]),
    }
    changed = in_fresh_process(extension, blend, EVERY_OPERATOR, folder=str(tmp_path), operators=operators)
    asked = {
        "bake colours": ["attribute:Sphere:Gouraud", "colour:Sphere:active", "colour:Sphere:render"],
        "bake colours, preview and remove it": ["attribute:Sphere:Flat", "colour:Sphere:active", "colour:Sphere:render"],
        "bake an image to a file": ["file:bakes/hero.png:", "image:Phong_Hero:"],
        "recompute normals": ["attribute:Sphere.001:custom_normal", "attribute:Sphere:custom_normal"],
        "diffuse from base, specular from principled": [],
        "preview the models": ["image:Shading Models Preview:"],
        "export an image": ["file:bakes/paint.tif:"],
    }
    assert changed == asked


def test_a_bake_the_artist_saved_to_a_file_is_not_packed_into_the_blend(tmp_path, extension):
    """A bake without a file is packed when the .blend is saved, so it survives. But once the
    artist had saved it to a file of their own (Image → Save As) and looked at it again,
    saving the .blend packed it all the same: the file then read a copy inside the .blend
    instead of the artist's file. A bake that a file holds is left to that file."""
    quad()
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    got = in_fresh_process(extension, blend, """
select_only(bpy.data.objects["Quad"])
assert bpy.ops.shading_models.bake(target="IMAGE", model="PHONG", resolution=64, name="Bake") == {"FINISHED"}
image = bpy.data.images["Bake"]
image.filepath_raw, image.file_format = values["file"], "OPEN_EXR"
image.save()  # Image → Save As
len(image.pixels)  # the artist looks at it: its pixels are loaded again
assert bpy.ops.wm.save_mainfile() == {"FINISHED"}
bpy.ops.wm.open_mainfile(filepath=values["blend"])
image = bpy.data.images["Bake"]
result({"packed": image.packed_file is not None, "path": image.filepath_raw, "source": image.source})
""", file=str(tmp_path / "artist's bake.exr"))
    assert got == {"packed": False, "path": str(tmp_path / "artist's bake.exr"), "source": "FILE"}


def test_the_preview_on_a_library_override_comes_off_after_reopening(tmp_path, extension):
    """Blender keeps no custom property of a library-override object (measured: gone after
    save and reopen), where the preview used to keep what each slot showed: reopened, the
    object showed the preview for good (Remove Preview Material greyed out) and its own
    material was out of its slot. What a slot showed now rides on the slot's material."""
    library = artist.character_library(tmp_path / "character.blend")
    shot = artist.override_shot(tmp_path / "shot.blend", library, editable_mesh=False)
    bpy.ops.wm.open_mainfile(filepath=str(shot))
    body = artist.local_object("Body")
    select_only(body)
    assert bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=SIZE, preview_material=True) == {"FINISHED"}
    bpy.ops.wm.save_as_mainfile(filepath=str(shot))
    got = in_fresh_process(extension, shot, """
body = next(o for o in bpy.data.objects if o.name == "Body" and o.library is None)
select_only(body)
shown = [[s.link, s.material.name] for s in body.material_slots]
assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
result({"shown": shown, "after": [[s.link, s.material.name] for s in body.material_slots]})
""")
    assert got["shown"] == [["OBJECT", "Shading Models Preview: Phong_Body"]]
    assert got["after"] == [["DATA", "Skin"]]


def test_remove_preview_in_edit_mode_says_to_leave_it():
    """Greyed in Edit Mode with "No selected object shows the bake preview material" while
    the slot showed it (a stranger's pass): the reason given is now the mode."""
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError, match="Material slots change in Object Mode: leave the current mode first"):
            bpy.ops.shading_models.remove_preview()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.ops.shading_models.remove_preview() == {"FINISHED"}
    with pytest.raises(RuntimeError, match="No selected object shows the bake preview material"):
        bpy.ops.shading_models.remove_preview()
