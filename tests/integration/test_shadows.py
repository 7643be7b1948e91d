"""Shadows (V_l) and ambient occlusion (A) in every model and target, which objects cast
shadows (as Cycles), and that a bake with rays adds nothing to the file (issue 23)."""

import bpy
import numpy as np
import pytest

import scenes
from scenes import select_only

MODELS = ("FLAT", "GOURAUD", "PHONG", "FAST_PHONG")


def white():
    return scenes.material("White", ka=0.0, kd=1.0, ks=0.0, diffuse_source="CUSTOM", diffuse_color=(1.0, 1.0, 1.0))


def floor_and_box(box_size=1.0, cuts=20):
    """A 4 × 4 floor of ``cuts`` × ``cuts`` quads with its UV map, and a box hovering over
    its middle (|x|, |y| < box_size/2, from z = 0.5 up), under a sun straight above."""
    floor = scenes.uv_plane("Floor", size=4.0, cuts=cuts)
    box = scenes.cube("Box", location=(0.0, 0.0, 0.5 + box_size / 2.0), size=box_size)
    scenes.sun((0.0, 0.0, 1.0))
    mat = white()
    floor.data.materials.append(mat)
    box.data.materials.append(mat)
    return floor, box


def under_box(points, half=0.5):
    """Which (N, ≥2) points lie under the box (inside), and which clearly outside its shadow."""
    inside = (np.abs(points[:, 0]) < half - 1e-6) & (np.abs(points[:, 1]) < half - 1e-6)
    outside = (np.abs(points[:, 0]) > half + 1e-6) | (np.abs(points[:, 1]) > half + 1e-6)
    return inside, outside


def vertex_xy(obj):
    return np.array([v.co[:2] for v in obj.data.vertices])


def corner_xy(obj):
    """Per face corner, its face's centroid (FLAT's evaluation point)."""
    centres = np.array([p.center[:2] for p in obj.data.polygons])
    return np.repeat(centres, [p.loop_total for p in obj.data.polygons], axis=0)


def texel_xy(size, floor_size=4.0):
    """The floor's point at each texel centre of a size² image (its UVs map it onto 0–1)."""
    centres = (np.arange(size) + 0.5) / size * floor_size - floor_size / 2.0
    x, y = np.meshgrid(centres, centres)
    return np.stack([x.ravel(), y.ravel()], axis=1)


def bake(obj, **options):
    select_only(obj)
    result = bpy.ops.shading_models.bake(**options)
    assert result == {"FINISHED"}, options
    return result


@pytest.mark.parametrize("model", MODELS)
def test_a_box_shadows_the_floor_under_it_in_a_colour_attribute(model):
    floor, _ = floor_and_box()
    bake(floor, model=model, name="Plain")
    bake(floor, model=model, name="Shadowed", shadows=True)
    plain = scenes.colors(floor.data, "Plain")[:, 0]
    shadowed = scenes.colors(floor.data, "Shadowed")[:, 0]
    where = corner_xy(floor) if model == "FLAT" else vertex_xy(floor)  # FLAT: lit at each face's centroid
    inside, outside = under_box(where)
    np.testing.assert_allclose(plain, 1.0, atol=1e-6)
    assert inside.sum() >= 16
    np.testing.assert_array_equal(shadowed[inside], 0.0)
    np.testing.assert_allclose(shadowed[outside], 1.0, atol=1e-6)


@pytest.mark.parametrize("model", MODELS)
def test_a_box_shadows_the_floor_under_it_in_an_image(model):
    floor, _ = floor_and_box(cuts=8)
    size = 64
    bake(floor, model=model, target="IMAGE", name="Shadowed", resolution=size, margin=0, shadows=True)
    pixels = scenes.image_pixels("Shadowed").reshape(-1, 4)[:, 0]
    if model == "GOURAUD":  # interpolated between the vertices: exact only at the texels of lit or dark faces
        return _check_gouraud_image(pixels, size)
    inside, outside = under_box(texel_xy(size))  # the cuts put face edges on the box's outline
    np.testing.assert_array_equal(pixels[inside], 0.0)
    np.testing.assert_allclose(pixels[outside], 1.0, atol=1e-5)


def _check_gouraud_image(pixels, size):
    # Faces of 0.5 × 0.5: the box's outline runs along face edges, so the four faces under the
    # box are dark at all their vertices and the faces two away are lit at all theirs.
    xy = texel_xy(size)
    inside, _ = under_box(xy)
    far = (np.abs(xy[:, 0]) > 1.0) | (np.abs(xy[:, 1]) > 1.0)
    np.testing.assert_array_equal(pixels[inside], 0.0)
    np.testing.assert_allclose(pixels[far], 1.0, atol=1e-5)


def test_a_udim_bake_shadows_each_tile(installed, tmp_path):
    floor, _ = floor_and_box(cuts=8)
    uv = np.empty(len(floor.data.loops) * 2, np.float32)
    floor.data.uv_layers["UVMap"].data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    uv[:, 0] *= 2.0  # the floor's UVs over tiles 1001 (x < 0) and 1002 (x > 0)
    floor.data.uv_layers["UVMap"].data.foreach_set("uv", uv.ravel())
    path = tmp_path / "tiles.<UDIM>.exr"
    bake(floor, model="PHONG", target="IMAGE", name="Tiles", resolution=64, margin=0, udim=True, shadows=True,
         filepath=str(path), file_depth="FLOAT")
    assert sorted(t.number for t in bpy.data.images["Tiles"].tiles) == [1001, 1002]
    read = installed("addon.blender.files").read_pixels
    ys = (np.arange(64) + 0.5) / 64 * 4.0 - 2.0
    for number, x0 in ((1001, -2.0), (1002, 0.0)):
        pixels = read(str(path).replace("<UDIM>", str(number)))[..., 0]  # bottom row first
        xs = (np.arange(64) + 0.5) / 64 * 2.0 + x0
        inside = (np.abs(ys)[:, None] < 0.5) & (np.abs(xs)[None, :] < 0.5)
        outside = (np.abs(ys)[:, None] > 0.6) | (np.abs(xs)[None, :] > 0.6)
        assert inside.sum() >= 64
        np.testing.assert_array_equal(pixels[inside], 0.0, err_msg=f"tile {number}")
        assert pixels[outside].min() > 0.99, f"tile {number}"


def test_the_preview_shows_the_shadow(installed):
    floor, box = floor_and_box()
    scenes.camera(location=(0.0, 0.0, 8.0), look_at=(0.0, 0.0, 0.0), ortho=True)
    box.hide_set(True)  # out of the preview's selection; it still casts (render-visible)
    select_only(floor)
    preview = installed("addon.targets.preview")
    surface = installed("addon.surface")
    inputs = surface.gather(bpy.context, [floor])
    for rays in (False, True):
        options = preview.PreviewOptions(models=("PHONG",), samples=1, resolution=64, shadows=rays)
        result = installed("addon.targets.base").run(preview.TARGET, inputs, options)
        tile = result.tiles["PHONG"]
        middle = tile[tile.shape[0] // 2, tile.shape[1] // 2]
        assert middle[3] == 1.0 and middle[0] == pytest.approx(0.0 if rays else 1.0, abs=1e-6)


# --- which objects cast, as Cycles ------------------------------------------------------------


def shadow_under_box(floor, **options):
    """The floor's Gouraud bake with shadows, at the vertices under the box."""
    bake(floor, model="GOURAUD", name="Shadowed", shadows=True, **options)
    inside, _ = under_box(vertex_xy(floor))
    return scenes.colors(floor.data, "Shadowed")[inside, 0]


def test_an_object_disabled_for_render_casts_no_shadow_and_one_hidden_in_the_viewport_does():
    floor, box = floor_and_box()
    box.hide_set(True)  # the eye: Cycles renders it
    assert (shadow_under_box(floor) == 0.0).all()
    box.hide_set(False)
    box.hide_viewport = True  # the monitor: Blender does not evaluate it, Cycles renders it
    assert (shadow_under_box(floor) == 0.0).all()
    box.hide_viewport = False
    box.hide_render = True
    np.testing.assert_allclose(shadow_under_box(floor), 1.0, atol=1e-6)


def test_an_object_with_its_shadow_ray_visibility_off_casts_no_shadow():
    floor, box = floor_and_box()
    box.visible_shadow = False
    np.testing.assert_allclose(shadow_under_box(floor), 1.0, atol=1e-6)


def test_a_light_whose_cast_shadow_is_off_casts_none():
    floor, _ = floor_and_box()
    bpy.data.objects["Sun"].data.use_shadow = False
    np.testing.assert_allclose(shadow_under_box(floor), 1.0, atol=1e-6)


def test_light_linking_blockers_decide_what_shadows_a_light():
    floor, box = floor_and_box()
    sun = bpy.data.objects["Sun"]
    blockers = bpy.data.collections.new("Blockers")
    blockers.objects.link(floor)  # the box is left out: only the floor blocks the sun
    sun.light_linking.blocker_collection = blockers
    np.testing.assert_allclose(shadow_under_box(floor), 1.0, atol=1e-6)
    blockers.objects.link(box)
    assert (shadow_under_box(floor) == 0.0).all()


def test_instances_cast_shadows():
    floor, box = floor_and_box()
    collection = bpy.data.collections.new("Boxes")
    for other in box.users_collection:
        other.objects.unlink(box)
    collection.objects.link(box)  # in no scene: only its instance renders
    instancer = bpy.data.objects.new("Instancer", None)
    instancer.instance_type = "COLLECTION"
    instancer.instance_collection = collection
    bpy.context.scene.collection.objects.link(instancer)
    assert (shadow_under_box(floor) == 0.0).all()
    instancer.location = (1.0, 1.0, 0.0)  # the shadow moves with the instance
    np.testing.assert_allclose(shadow_under_box(floor)[:1], 1.0, atol=1e-6)


def test_a_light_with_a_radius_is_said_to_cast_hard_shadows(capfd):
    floor, _ = floor_and_box()
    bpy.data.objects["Sun"].data.angle = 0.0
    lamp = scenes.point_light((0.0, 0.0, 3.0), name="Lamp")
    lamp.data.shadow_soft_size = 0.25
    bake(floor, model="GOURAUD", shadows=True)
    out = capfd.readouterr().out
    assert "Hard shadows" in out and "'Lamp' (radius 0.25)" in out and "'Sun'" not in out.split("Hard shadows")[1]
    bake(floor, model="GOURAUD", name="Again")
    assert "Hard shadows" not in capfd.readouterr().out  # without shadows nothing to say


# --- ambient occlusion ------------------------------------------------------------------------


def test_ambient_occlusion_multiplies_the_ambient_term_only_and_the_same_bake_is_the_same():
    floor, box = floor_and_box()
    box.location.z = 0.5 + 0.05  # a box almost on the floor: the floor around it is occluded
    mat = floor.data.materials[0]
    mat.shading_models.ka = 0.5
    bake(floor, model="GOURAUD", name="Plain")
    bake(floor, model="GOURAUD", name="Occluded", ambient_occlusion=True, ao_samples=32, ao_distance=1.0)
    bake(floor, model="GOURAUD", name="Again", ambient_occlusion=True, ao_samples=32, ao_distance=1.0)
    bake(floor, model="GOURAUD", name="Parts", ambient_occlusion=True, ao_samples=32, ao_distance=1.0,
         terms={"AMBIENT", "DIFFUSE", "OCCLUSION"}, split_terms=True)
    plain, occluded = scenes.colors(floor.data, "Plain")[:, 0], scenes.colors(floor.data, "Occluded")[:, 0]
    np.testing.assert_array_equal(occluded, scenes.colors(floor.data, "Again")[:, 0])
    ambient, diffuse = scenes.colors(floor.data, "Parts Ambient")[:, 0], scenes.colors(floor.data, "Parts Diffuse")[:, 0]
    a = scenes.colors(floor.data, "Parts Occlusion")[:, 0]
    np.testing.assert_allclose(diffuse, plain - 0.5, atol=1e-6)  # no shadows asked: the diffuse term as it was
    np.testing.assert_allclose(ambient, 0.5 * a, atol=1e-6)
    np.testing.assert_allclose(occluded, 0.5 * a + diffuse, atol=1e-6)
    xy = vertex_xy(floor)
    near = (np.abs(xy) < 0.75).all(axis=1) & ~(np.abs(xy) < 0.45).all(axis=1)
    far = (np.abs(xy) > 1.6).any(axis=1)
    assert a[near].max() < 0.95 and a[far].min() > 0.999 and 0.0 < a.min()


def test_the_occlusion_term_alone_needs_no_ambient_occlusion_option_and_no_light():
    floor, _ = floor_and_box()
    bpy.data.objects.remove(bpy.data.objects["Sun"])
    bake(floor, model="GOURAUD", name="A", terms={"OCCLUSION"}, ao_samples=8)
    a = scenes.colors(floor.data, "A")
    np.testing.assert_array_equal(a[:, 0], a[:, 1])
    assert a[:, 0].min() < 1.0 and a[:, 0].max() == pytest.approx(1.0)


def test_the_occlusion_term_added_to_others_is_refused_with_the_way_out():
    floor, _ = floor_and_box()
    select_only(floor)
    with pytest.raises(RuntimeError, match="Split Terms on, or packed into an image channel"):
        bpy.ops.shading_models.bake(model="GOURAUD", terms={"AMBIENT", "OCCLUSION"})
    assert "Gouraud" not in floor.data.color_attributes
    bake(floor, model="GOURAUD", terms={"AMBIENT", "OCCLUSION"}, split_terms=True)
    bake(floor, model="PHONG", target="IMAGE", name="Packed", resolution=64, pack_r="AMBIENT", pack_g="OCCLUSION",
         terms={"AMBIENT", "OCCLUSION"})


# --- nothing added to the file ----------------------------------------------------------------


def inventory():
    """Every datablock of the file by collection, and every mesh's attributes."""
    kinds = ("objects", "meshes", "node_groups", "scenes", "collections", "materials", "images", "worlds", "lights",
             "texts", "pointclouds")
    out = {kind: sorted(d.name for d in getattr(bpy.data, kind)) for kind in kinds if hasattr(bpy.data, kind)}
    out["attributes"] = {m.name: sorted(a.name for a in m.attributes) for m in bpy.data.meshes}
    out["view layers"] = sorted(layer.name for s in bpy.data.scenes for layer in s.view_layers)
    return out


@pytest.mark.parametrize("target", ["VERTEX_COLORS", "IMAGE"])
def test_a_bake_with_rays_adds_to_the_file_only_what_it_bakes_and_one_undo_step(target, undo):
    floor, _ = floor_and_box(cuts=8)
    scenes.camera()
    select_only(floor)
    undo.baseline()
    before = inventory()
    before_again = inventory()
    options = {"model": "PHONG", "target": target, "name": "Rays", "shadows": True, "ambient_occlusion": True,
               "ao_samples": 4, "resolution": 16}
    assert undo.call(bpy.ops.shading_models.bake, **options) == {"FINISHED"}
    after = inventory()
    added = "Rays"
    if target == "IMAGE":
        assert after.pop("images") == sorted([*before.pop("images"), added])
    else:
        assert after["attributes"].pop("Floor") == sorted([*before["attributes"].pop("Floor"), added])
    assert after == before
    undo.undo()  # one step back: the file as it was before the bake
    assert inventory() == before_again


def test_a_failing_bake_with_rays_adds_nothing(tmp_path):
    floor, _ = floor_and_box(cuts=8)
    select_only(floor)
    before = inventory()
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    with pytest.raises(RuntimeError, match="is a file, not a folder"):
        bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", name="Rays", shadows=True, ambient_occlusion=True,
                                    ao_samples=4, resolution=64, filepath=str(blocked / "rays.png"))
    assert inventory() == before


def test_a_bake_of_an_empty_selection_of_casters_and_no_lights_is_plain_ambient():
    floor = scenes.uv_plane("Floor", size=2.0, cuts=2)
    floor.data.materials.append(scenes.material("Grey", ka=0.5, kd=0.5, ks=0.0, diffuse_source="CUSTOM",
                                                diffuse_color=(1.0, 1.0, 1.0)))
    floor.visible_shadow = False  # nothing casts
    bake(floor, model="GOURAUD", name="Rays", shadows=True, ambient_occlusion=True)
    np.testing.assert_allclose(scenes.colors(floor.data, "Rays")[:, 0], 0.5, atol=1e-6)


def test_an_object_of_a_background_set_casts_shadows():
    floor, box = floor_and_box()
    props = bpy.data.scenes.new("Props")
    for other in box.users_collection:
        other.objects.unlink(box)
    props.collection.objects.link(box)  # the box only in the set: Cycles renders it there
    bpy.context.scene.background_set = props
    assert (shadow_under_box(floor) == 0.0).all()
    bpy.context.scene.background_set = None
    np.testing.assert_allclose(shadow_under_box(floor), 1.0, atol=1e-6)


def test_a_caster_hidden_with_the_monitor_icon_and_with_modifiers_is_said_to_cast_without_them(capfd):
    floor, box = floor_and_box()
    box.modifiers.new("Bevel", "BEVEL")
    box.hide_viewport = True
    assert (shadow_under_box(floor) == 0.0).all()
    assert "'Box': hidden in the viewport (monitor icon)" in capfd.readouterr().out
