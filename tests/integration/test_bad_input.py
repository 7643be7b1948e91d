"""Bad input: a clear error, and nothing written that was not asked for."""

import bpy
import numpy as np
import pytest

import scenes
import state
from fresh import in_fresh_process
from scenes import colors, select_only


def bake(**options):
    return bpy.ops.shading_models.bake(**options)


def test_no_selected_mesh_greys_the_button_out():
    scenes.camera()
    select_only(bpy.context.scene.camera)
    assert not bpy.ops.shading_models.bake.poll()
    assert not bpy.ops.shading_models.recompute_normals.poll()


def test_non_mesh_objects_are_skipped_and_named(capfd):
    sphere = scenes.uv_sphere()
    light = scenes.sun()
    select_only(sphere, light)
    scenes.camera()
    assert bake() == {"FINISHED"}
    assert "Skipped objects that are not meshes: Sun" in capfd.readouterr().out
    assert "Gouraud" in sphere.data.color_attributes


def test_specular_without_a_camera_is_an_error_and_writes_nothing():
    sphere = scenes.uv_sphere()
    scenes.sun()
    select_only(sphere)
    before = state.snapshot()
    for target in ("VERTEX_COLORS", "IMAGE"):
        with pytest.raises(RuntimeError, match="no camera"):
            bake(target=target, resolution=64)
    assert state.snapshot() == before
    sphere.data.materials.append(scenes.material("Matte", ks=0.0))
    assert bake() == {"FINISHED"}, "without a specular term no viewer is needed"


def test_no_lights_bakes_ambient_only_with_a_warning(capfd):
    sphere = scenes.uv_sphere()
    sphere.data.materials.append(scenes.material("M", ka=0.5, diffuse_color=(0.2, 0.4, 0.6)))
    select_only(sphere)
    assert bake() == {"FINISHED"}
    assert "ambient light only" in capfd.readouterr().out
    np.testing.assert_allclose(colors(sphere.data, "Gouraud")[:, :3], np.tile([0.1, 0.2, 0.3], (len(sphere.data.vertices), 1)), rtol=1e-6)


def test_zero_area_faces_loose_vertices_and_empty_meshes_give_no_nan():
    mesh = bpy.data.meshes.new("Broken")
    verts = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (0, 0, 0), (5, 5, 5)]
    mesh.from_pydata(verts, [], [(0, 1, 2), (0, 1, 3), (0, 4, 2)])  # a good, a collinear, a collapsed face; a loose vertex
    broken = bpy.data.objects.new("Broken", mesh)
    empty = bpy.data.objects.new("Empty", bpy.data.meshes.new("Empty"))
    for obj in (broken, empty):
        bpy.context.scene.collection.objects.link(obj)
    scenes.point_light((0.2, 0.2, 2))
    scenes.camera()
    select_only(broken, empty)
    for model in ("FLAT", "GOURAUD"):
        assert bake(model=model) == {"FINISHED"}
        got = colors(broken.data, "Flat" if model == "FLAT" else "Gouraud")
        assert np.all(np.isfinite(got))
        assert len(colors(empty.data, "Flat" if model == "FLAT" else "Gouraud")) == 0
    assert bpy.ops.shading_models.recompute_normals() == {"FINISHED"}


def test_a_modifier_that_changes_topology_is_refused_for_vertex_colours():
    sphere = scenes.uv_sphere()
    sphere.modifiers.new("Subdivision", "SUBSURF")
    scenes.sun()
    scenes.camera()
    sphere.data.color_attributes.new("Gouraud", "BYTE_COLOR", "CORNER")  # an old bake it must not replace
    select_only(sphere)
    before = state.snapshot()
    with pytest.raises(RuntimeError, match="The modifier .Subdivision. .Subdivision Surface. of .Sphere. changes its topology.*: apply it .*or bake to an image"):
        bake()
    assert state.snapshot() == before


def lit_sphere():
    """A UV sphere under a sun, seen by a camera, selected and active."""
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    return sphere


def test_a_name_taken_by_another_kind_of_attribute_is_refused():
    lit_sphere()
    before = state.snapshot()
    for name in ("UVMap", "position", ".corner_vert"):
        with pytest.raises(RuntimeError):
            bake(name=name)
    assert state.snapshot() == before


def test_linked_library_data_is_refused(tmp_path):
    library_path = tmp_path / "library.blend"
    sphere = scenes.uv_sphere(name="LibrarySphere")
    bpy.data.libraries.write(str(library_path), {sphere, sphere.data})
    bpy.data.objects.remove(sphere)
    with bpy.data.libraries.load(str(library_path), link=True) as (source, target):
        target.objects = ["LibrarySphere"]
    linked = target.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    scenes.sun()
    scenes.camera()
    select_only(linked)
    with pytest.raises(RuntimeError, match="linked from a library"):
        bake()
    with pytest.raises(RuntimeError, match="linked from a library"):
        bpy.ops.shading_models.recompute_normals()


def test_an_image_bake_with_the_preview_on_a_linked_object_is_refused_before_anything_is_made(tmp_path):
    """A linked object's image bake is allowed (it writes only the image), but its slots are
    read-only: with the preview material it was baked, its slot's link switched, and then
    Blender refused the material (a raw AttributeError, an image and a material left over).
    Now refused at once, naming the object; without the preview the bake still works."""
    library_path = tmp_path / "library.blend"
    sphere = scenes.uv_sphere(name="LibrarySphere")
    sphere.data.materials.append(scenes.material("LibraryMat"))
    bpy.data.libraries.write(str(library_path), {sphere, sphere.data, sphere.data.materials[0]})
    bpy.data.objects.remove(sphere)
    with bpy.data.libraries.load(str(library_path), link=True) as (source, target):
        target.objects = ["LibrarySphere"]
    linked = target.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    scenes.sun()
    scenes.camera()
    select_only(linked)
    slots = [(slot.link, slot.material.name) for slot in linked.material_slots]
    before = state.snapshot()
    with pytest.raises(RuntimeError, match="'LibrarySphere' is linked from a library.*bake without Preview Material"):
        bake(target="IMAGE", resolution=32, name="Shown", preview_material=True)
    assert state.snapshot() == before
    assert [(slot.link, slot.material.name) for slot in linked.material_slots] == slots
    assert "Shown" not in bpy.data.images
    assert not [m for m in bpy.data.materials if m.name.startswith("Shading Models Preview")]
    assert bake(target="IMAGE", resolution=32, name="Shown") == {"FINISHED"}


@pytest.mark.parametrize("options, message", [
    ({"target": "IMAGE", "width": 65536, "height": 64}, "Image width 65536 is outside 1–16384 pixels"),
    ({"target": "IMAGE", "resolution": 65536}, "Image width 65536 is outside 1–16384 pixels"),
    ({"target": "IMAGE", "resolution": 0}, "Image width 0 is outside 1–16384 pixels"),
    ({"ambient_occlusion": True, "ao_samples": 2000}, "AO Samples 2000 must be between 1 and 1024"),
    ({"ambient_occlusion": True, "ao_samples": 0}, "AO Samples 0 must be between 1 and 1024"),
    ({"ambient_occlusion": True, "ao_distance": -1.0}, "AO Distance -1.0 must be a distance above 0"),
    ({"ambient_occlusion": True, "ao_distance": 0.0}, "AO Distance 0.0 must be a distance above 0"),
    ({"terms": {"DIFFUSE", "AMBIENT"}, "pack_r": "DIFFUSE", "pack_g": "AMBIENT"}, "Pack R and G apply to image bakes"),
], ids=["width", "resolution", "zero", "ao many", "ao none", "ao negative", "ao zero", "pack on colours"])
def test_values_a_script_gives_out_of_range_are_errors_not_clamped(options, message):
    """Hard limits on the operator's properties made Blender clamp them without a word (a
    stranger's pass: width 65536 baked 16384 wide, 2000 AO rays baked 1024, an AO distance
    of -1 baked no occlusion, packing on a colour bake gave the sum): the documented errors
    now come, as the CLI gives them, and nothing is written."""
    lit_sphere()
    before = state.snapshot()
    with pytest.raises(RuntimeError, match=message):
        bake(**options)
    assert state.snapshot() == before


def test_a_colour_bake_after_a_packed_image_bake_is_not_packed():
    """Packing given to one call is not remembered into the next (the colour bake would refuse it)."""
    lit_sphere()
    assert bake(target="IMAGE", resolution=32, terms={"DIFFUSE", "AMBIENT"}, pack_r="DIFFUSE") == {"FINISHED"}
    assert bake(target="VERTEX_COLORS") == {"FINISHED"}


def test_a_bake_that_resizes_an_existing_image_is_checked_as_a_new_one(monkeypatch, installed):
    """A resized image's pixels are made anew: its estimate is a new image's, not one whose
    pixels the baseline holds (a stranger's pass baked a 64² image at 16384², refused as a
    new image, to 8.3 GiB past the 8 GiB limit)."""
    memory = installed("addon.targets.memory")
    lit_sphere()
    size = 256
    held = memory.image_bake_bytes(size * size, [(True, True)], [None])
    new = memory.image_bake_bytes(size * size, [(True, False)], [None])
    assert held < new
    monkeypatch.setattr(memory, "LIMIT", (held + new) // 2)
    bpy.data.images.new("AtSize", size, size, float_buffer=True)
    assert bake(target="IMAGE", name="AtSize", resolution=size) == {"FINISHED"}, "its pixels are held already"
    small = bpy.data.images.new("Small", 16, 16, float_buffer=True)
    with pytest.raises(RuntimeError, match="256×256 bake of 1 image needs about"):
        bake(target="IMAGE", name="Small", resolution=size)
    assert tuple(small.size) == (16, 16)
    with pytest.raises(RuntimeError, match="needs about"):
        bake(target="IMAGE", name="Brand New", resolution=size)


def test_a_preview_that_a_slot_refuses_gives_every_slot_back(monkeypatch, installed):
    """Should a slot refuse the preview part-way (a failure not checked beforehand), the
    slots already switched get back what they showed."""
    preview_slots = installed("addon.blender.preview_slots")
    sphere = scenes.uv_sphere()
    first, second = scenes.material("First"), scenes.material("Second")
    sphere.data.materials.append(first)
    sphere.data.materials.append(second)
    sphere.material_slots[1].link = "OBJECT"
    sphere.material_slots[1].material = scenes.material("Own")
    real = preview_slots.slot_preview
    calls = []

    def refusing(base, link, own):
        calls.append(link)
        if len(calls) == 2:
            raise RuntimeError("refused")
        return real(base, link, own)

    monkeypatch.setattr(preview_slots, "slot_preview", refusing)
    with pytest.raises(RuntimeError, match="refused"):
        preview_slots.show_preview(sphere, preview_slots.preview_material())
    assert [(slot.link, slot.material.name) for slot in sphere.material_slots] == [("DATA", "First"), ("OBJECT", "Own")]
    sphere.material_slots[0].link = "OBJECT"
    assert sphere.material_slots[0].material is None, "the first slot's object-level material is none again"


# --- messages that tell the truth, on a saved file in a fresh process --------------------------

# Each named bake in a fresh process: (result or error, the reports, whether a traceback was
# printed); with ``values["disable_cycles"]`` the Cycles add-on is disabled first.
MESSAGES = """
import io, contextlib
if values.get("disable_cycles"):
    assert bpy.ops.preferences.addon_disable(module="cycles") == {"FINISHED"}
out = {}
for name, options in values["bakes"].items():
    obj = bpy.data.objects[name]
    select_only(obj)
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            outcome = sorted(bpy.ops.shading_models.bake(**options))
        except RuntimeError as error:
            outcome = str(error)
    out[name] = {"outcome": outcome, "log": stdout.getvalue(), "traceback": "Traceback" in stderr.getvalue()}
result(out)
"""


def test_messages_name_the_modifier_the_muted_bsdf_and_the_disabled_cycles_add_on(tmp_path, extension):
    """An artist's file: a rigged body with a Subdivision Surface after its Armature, a
    statue whose Principled BSDF is muted, a painted prop whose Diffuse Source is Cycles
    Albedo. The topology error names the Subdivision modifier (not the Armature); the muted
    BSDF is said to be muted (Cycles renders it black), not "not a Principled BSDF"; with
    the Cycles add-on disabled the albedo bake says so and how to fix it, with no traceback
    (before: a TypeError about the render engine enum, and its traceback)."""
    body = scenes.uv_sphere("Rig Body", segments=8, rings=4)
    rig = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.scene.collection.objects.link(rig)
    body.modifiers.new("Armature", "ARMATURE").object = rig
    body.modifiers.new("Subdivision", "SUBSURF")
    statue = scenes.uv_sphere("Statue", segments=8, rings=4, location=(3, 0, 0))
    stone = scenes.material("Stone")
    if stone.node_tree is None:  # Blender 4.5 makes new materials without nodes
        stone.use_nodes = True
    stone.node_tree.nodes["Principled BSDF"].mute = True
    statue.data.materials.append(stone)
    prop = scenes.uv_sphere("Prop", segments=8, rings=4, location=(-3, 0, 0))
    paint = scenes.material("Paint", diffuse_source="CYCLES_ALBEDO")
    if paint.node_tree is None:
        paint.use_nodes = True
    prop.data.materials.append(paint)
    scenes.sun()
    scenes.camera()
    path = tmp_path / "messages.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    got = in_fresh_process(extension, path, MESSAGES, bakes={"Rig Body": {}, "Statue": {}})
    topology = got["Rig Body"]["outcome"]
    assert "The modifier 'Subdivision' (Subdivision Surface) of 'Rig Body' changes its topology" in topology, topology
    assert "Armature" not in topology and "apply it" in topology
    statue_log = got["Statue"]["log"]
    assert got["Statue"]["outcome"] == ["FINISHED"]
    assert "its Principled BSDF 'Principled BSDF' is muted, which Cycles renders black" in statue_log, statue_log
    assert "not a Principled BSDF" not in statue_log
    got = in_fresh_process(extension, path, MESSAGES, bakes={"Prop": {}}, disable_cycles=True)["Prop"]
    assert "the Cycles Render Engine add-on is disabled: enable it (Edit → Preferences → Add-ons)" in got["outcome"], got
    assert not got["traceback"]


# Each case in a fresh process: select the object, bake (its options), then run the
# advice's code (as an artist would follow it) and bake again; the outcomes, and the texels
# the second bake covered (the image's alpha).
FOLLOW_THE_ADVICE = """
out = {}
for name, case in values["cases"].items():
    obj = bpy.data.objects[name]
    select_only(obj)
    try:
        first = sorted(bpy.ops.shading_models.bake(target="IMAGE", resolution=64, name=name, **case["options"]))
    except RuntimeError as error:
        first = str(error)
    made = name in bpy.data.images
    exec(case["advice"], {"bpy": bpy, "np": np, "obj": obj, "case": case})
    second = sorted(bpy.ops.shading_models.bake(target="IMAGE", resolution=64, name=name, **case["then"]))
    image = bpy.data.images[name]
    alpha = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(alpha)
    out[name] = {"first": first, "second": second, "covered": int((alpha[3::4] > 0).sum()), "made": made}
result(out)
"""

SET_UVS = """
layer = obj.data.uv_layers["UVMap"]
uv = np.empty(len(layer.data) * 2, np.float32)
layer.data.foreach_get("uv", uv)
uv = uv.reshape(-1, 2)
"""


def test_a_bake_that_covers_no_texel_is_an_error_whose_advice_works(tmp_path, extension):
    """UVs collapsed to a point (an unwrapped import), UVs all past the UDIM tiles, UVs all
    outside 0–1 for an ordinary image, and UV islands smaller than a texel: each bake covered
    no texel and said FINISHED with an empty image; now each is an error, nothing is made,
    and doing what the message says (unwrap; move the UVs into the tiles; turn on UDIM;
    scale the islands up) gives a bake that covers texels."""
    rng = np.random.default_rng(2)
    shapes = {
        "Collapsed": lambda uv: np.full_like(uv, 0.3),
        "Past Tiles": lambda uv: uv * 0.5 - (0.7, 0.0),
        "Outside": lambda uv: uv * 0.5 + (1.2, 0.1),
        "Specks": lambda uv: 0.5 + (uv - 0.5) * 1e-3 + rng.uniform(0, 1e-5, uv.shape),
    }
    for index, (name, shape) in enumerate(shapes.items()):
        plane = scenes.uv_plane(name, cuts=2)
        plane.location.x = 3 * index
        layer = plane.data.uv_layers["UVMap"]
        uv = np.empty(len(layer.data) * 2, np.float32)
        layer.data.foreach_get("uv", uv)
        layer.data.foreach_set("uv", np.asarray(shape(uv.reshape(-1, 2)), np.float32).ravel())
    scenes.sun()
    scenes.camera()
    path = tmp_path / "uvs.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    unwrap = "bpy.ops.object.mode_set(mode='EDIT')\nbpy.ops.mesh.select_all(action='SELECT')\n" \
             "bpy.ops.uv.unwrap()\nbpy.ops.object.mode_set(mode='OBJECT')\n"
    cases = {
        "Collapsed": {"options": {}, "then": {}, "advice": unwrap},
        "Past Tiles": {"options": {"udim": True}, "then": {"udim": True},
                       "advice": SET_UVS + "layer.data.foreach_set('uv', (uv + (1.0, 0.0)).ravel())\n"},
        "Outside": {"options": {}, "then": {"udim": True}, "advice": ""},
        "Specks": {"options": {}, "then": {},
                   "advice": SET_UVS + "layer.data.foreach_set('uv', (0.5 + (uv - 0.5) * 900).ravel())\n"},
    }
    got = in_fresh_process(extension, path, FOLLOW_THE_ADVICE, cases=cases)
    messages = {
        "Collapsed": "the UV map of 'Collapsed' has no area (every UV triangle is a point or a line): unwrap it",
        "Past Tiles": "the UVs of 'Past Tiles' lie outside every UDIM tile (the tiles hold 0 ≤ u < 10, v ≥ 0): move them",
        "Outside": "the UVs of 'Outside' lie outside 0–1, the only UV tile an ordinary image holds: turn on UDIM",
        "Specks": "the UV triangles of 'Specks' are too small to hold the centre of a texel of the 64×64 image",
    }
    for name, expected in messages.items():
        first = got[name]["first"]
        assert isinstance(first, str) and f"The bake covers no texel: {expected}" in first, (name, first)
        assert not got[name]["made"], f"{name}: the failed bake made no image"
        assert got[name]["second"] == ["FINISHED"] and got[name]["covered"] > 0, (name, got[name])
