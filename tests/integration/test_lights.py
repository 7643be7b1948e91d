"""Which lights count and how each is read: through ``shading_models.bake``, against the spec.

Expectations come from tests/integration/scenes.py (the spec's equation, its smoothstep
spot and attenuation written out) with each case's light placed by hand, and, for which
lights count at all, from Cycles' own bake of the same scene (the spec says: the lights
Blender's bake counts).
"""

import math

import bpy
import numpy as np
import pytest
from mathutils import Euler, Matrix, Vector

import scenes
from fresh import in_fresh_process
from scenes import colors, reference_color, select_only

# Cycles point lights of power P are the spec's point light of Il = P/(4π) under
# attenuation (0, 0, 1) wherever d > 1 (facts.md): every light here is 2 or more above the plane.
WATTS = 4 * math.pi


def grid(subdivisions=8, size=2.0):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=size)
    return bpy.context.object


def light(name, location, collection=None, kind="POINT"):
    data = bpy.data.lights.new(name, kind)
    data.energy = WATTS
    data.shadow_soft_size = 0.0
    data.shading_models.intensity = 1.0
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def collection(name, parent=None, linked=True):
    coll = bpy.data.collections.new(name)
    if linked:
        (parent or bpy.context.scene.collection).children.link(coll)
    return coll


def instancer(name, coll, location=(0, 0, 0), rotation=(0, 0, 0)):
    obj = bpy.data.objects.new(name, None)
    obj.instance_type = "COLLECTION"
    obj.instance_collection = coll
    obj.location = location
    obj.rotation_euler = rotation
    bpy.context.scene.collection.objects.link(obj)
    return obj


def layer(name):
    bpy.context.view_layer.update()
    return bpy.context.view_layer.layer_collection.children[name]


def linked_collection(tmp_path, name="Library Lights", location=(0.3, 0.2, 2.5)):
    """A collection with a light, written to a .blend and linked back from it."""
    coll = bpy.data.collections.new(name)
    lamp = light("Library Lamp", location, coll)
    path = tmp_path / "lights.blend"
    bpy.data.libraries.write(str(path), {coll}, fake_user=True)
    data = lamp.data
    bpy.data.objects.remove(lamp)
    bpy.data.lights.remove(data)
    bpy.data.collections.remove(coll)
    with bpy.data.libraries.load(str(path), link=True) as (source, target):
        target.collections = [name]
    linked = target.collections[0]
    assert linked.library is not None
    return linked


# Each case builds its light in one of Blender's ways and returns where the spec puts it
# (world position), or None when the light must not count.


def plain(tmp_path):
    light("Lamp", (0.4, -0.3, 2.2))
    return Vector((0.4, -0.3, 2.2))


def disabled_for_render(tmp_path):
    light("Lamp", (0.4, -0.3, 2.2)).hide_render = True
    return None


def without_diffuse_and_glossy_rays(tmp_path):
    lamp = light("Lamp", (0.4, -0.3, 2.2))
    lamp.visible_diffuse = lamp.visible_glossy = False  # Object Properties › Visibility › Ray Visibility
    return None


def hidden_with_the_eye(tmp_path):
    lamp = light("Lamp", (0.4, -0.3, 2.2))
    bpy.context.view_layer.update()
    lamp.hide_set(True)
    assert lamp.hide_get()
    return Vector((0.4, -0.3, 2.2))


def hidden_with_the_monitor(tmp_path):
    # Made hidden: Blender never evaluates it, so its matrix_world stays the identity.
    light("Lamp", (0.4, -0.3, 2.2)).hide_viewport = True
    return Vector((0.4, -0.3, 2.2))


def hidden_with_the_monitor_under_a_parent(tmp_path):
    parent = bpy.data.objects.new("Parent", None)
    parent.location = (0.5, 0, 1)
    parent.rotation_euler = (0, 0, math.pi / 2)
    bpy.context.scene.collection.objects.link(parent)
    lamp = light("Lamp", (0.3, 0.2, 1.5))
    lamp.parent = parent
    lamp.hide_viewport = True
    return Vector((0.5 - 0.2, 0.3, 2.5))  # rotated a quarter turn about z, then moved


def in_a_collection_disabled_for_render(tmp_path):
    coll = collection("Off")
    coll.hide_render = True
    light("Lamp", (0.4, -0.3, 2.2), coll)
    return None


def in_a_child_of_a_collection_disabled_for_render(tmp_path):
    outer = collection("Off")
    outer.hide_render = True
    light("Lamp", (0.4, -0.3, 2.2), collection("Inner", outer))
    return None


def in_a_collection_hidden_with_the_monitor(tmp_path):
    coll = collection("Hidden")
    coll.hide_viewport = True
    light("Lamp", (0.4, -0.3, 2.2), coll)
    return Vector((0.4, -0.3, 2.2))


def in_a_collection_hidden_with_the_eye(tmp_path):
    coll = collection("Hidden")
    light("Lamp", (0.4, -0.3, 2.2), coll)
    layer("Hidden").hide_viewport = True
    return Vector((0.4, -0.3, 2.2))


def in_a_collection_excluded_from_the_view_layer(tmp_path):
    coll = collection("Excluded")
    light("Lamp", (0.4, -0.3, 2.2), coll)
    layer("Excluded").exclude = True
    return None


def in_a_collection_instance(tmp_path):
    coll = collection("Rig", linked=False)
    coll.instance_offset = (1, 0, 0)
    light("Lamp", (1, 1, 0.5), coll)
    instancer("Instance", coll, (0.5, 0, 2), (0, 0, math.pi / 2))
    # (1, 1, 0.5) − offset = (0, 1, 0.5); a quarter turn: (−1, 0, 0.5); moved: (−0.5, 0, 2.5).
    return Vector((-0.5, 0, 2.5))


def in_a_nested_collection_instance(tmp_path):
    inner = collection("Inner", linked=False)
    light("Lamp", (0, 0.5, 0), inner)
    outer = collection("Outer", linked=False)
    nested = bpy.data.objects.new("Nested", None)
    nested.instance_type = "COLLECTION"
    nested.instance_collection = inner
    nested.location = (0.2, 0, 1)
    outer.objects.link(nested)
    instancer("Instance", outer, (0, 0, 1.5))
    return Vector((0.2, 0.5, 2.5))


def in_an_instanced_collection_hidden_with_the_monitor(tmp_path):
    coll = collection("Rig", linked=False)
    coll.hide_viewport = True
    light("Lamp", (0, 0, 1), coll)
    instancer("Instance", coll, (0.3, 0.3, 1.2))
    return Vector((0.3, 0.3, 2.2))


def from_an_instancer_hidden_with_the_monitor(tmp_path):
    coll = collection("Rig", linked=False)
    light("Lamp", (0, 0, 1), coll)
    instancer("Instance", coll, (0.3, 0.3, 1.2)).hide_viewport = True
    return Vector((0.3, 0.3, 2.2))


def from_an_instancer_disabled_for_render(tmp_path):
    coll = collection("Rig", linked=False)
    light("Lamp", (0, 0, 1), coll)
    instancer("Instance", coll, (0.3, 0.3, 1.2)).hide_render = True
    return None


def in_an_instanced_collection_disabled_for_render(tmp_path):
    coll = collection("Rig", linked=False)
    coll.hide_render = True
    light("Lamp", (0, 0, 1), coll)
    instancer("Instance", coll, (0.3, 0.3, 1.2))
    return None


def disabled_for_render_inside_an_instance(tmp_path):
    coll = collection("Rig", linked=False)
    light("Lamp", (0, 0, 1), coll).hide_render = True
    instancer("Instance", coll, (0.3, 0.3, 1.2))
    return None


def in_a_linked_collection(tmp_path):
    bpy.context.scene.collection.children.link(linked_collection(tmp_path))
    return Vector((0.3, 0.2, 2.5))


def in_an_instance_of_a_linked_collection(tmp_path):
    instancer("Instance", linked_collection(tmp_path), (-0.5, 0, 0.5))
    return Vector((-0.2, 0.2, 3.0))


CASES = [
    plain, disabled_for_render, without_diffuse_and_glossy_rays, hidden_with_the_eye, hidden_with_the_monitor,
    hidden_with_the_monitor_under_a_parent, in_a_collection_disabled_for_render,
    in_a_child_of_a_collection_disabled_for_render, in_a_collection_hidden_with_the_monitor,
    in_a_collection_hidden_with_the_eye, in_a_collection_excluded_from_the_view_layer,
    in_a_collection_instance, in_a_nested_collection_instance,
    in_an_instanced_collection_hidden_with_the_monitor, from_an_instancer_hidden_with_the_monitor,
    from_an_instancer_disabled_for_render, in_an_instanced_collection_disabled_for_render,
    disabled_for_render_inside_an_instance, in_a_linked_collection, in_an_instance_of_a_linked_collection,
]


def cycles(obj, samples=1) -> np.ndarray:
    """π × Cycles' DIFFUSE/DIRECT vertex bake of ``obj``: the spec's diffuse term (exact with
    one light in 1 sample; several lights are sampled one at a time, so they need more)."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    attributes = obj.data.color_attributes
    attributes.active_color = attributes.new("Cycles", "FLOAT_COLOR", "POINT")
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS") == {"FINISHED"}
    return math.pi * colors(obj.data, "Cycles")[:, :3]


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.__name__)
def test_the_lights_that_count_are_those_cycles_bakes_with(case, tmp_path, capfd):
    plane = grid()
    white = scenes.cycles_white(plane)
    bpy.context.scene.shading_models.attenuation = (0, 0, 1)
    expected_at = case(tmp_path)
    select_only(plane)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    out = capfd.readouterr().out
    got = colors(plane.data, "Gouraud")[:, :3]
    positions = [plane.matrix_world @ v.co for v in plane.data.vertices]
    up = Vector((0, 0, 1))
    if expected_at is None:
        np.testing.assert_array_equal(got, 0.0)
        assert "No lights enabled for render: ambient light only" in out
    else:
        lamp = next(obj for obj in bpy.data.objects if obj.type == "LIGHT")
        placed = [(lamp, Matrix.Translation(expected_at))]
        expected = np.array([reference_color(bpy.context.scene, white, p, up, lights=placed) for p in positions])
        assert expected.min() > 0.05  # the light reaches every vertex: a wrong place shows
        np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
        assert "ambient light only" not in out
    # scenes.counted_lights (used by every other test's reference) agrees with the case.
    counted = scenes.counted_lights(bpy.context.scene)
    assert [tuple(round(x, 6) for x in m.translation) for _, m, _ in counted] == (
        [] if expected_at is None else [tuple(round(x, 6) for x in expected_at)]
    )
    # And the spec's rule is Cycles' rule: Cycles lights the plane exactly when we do, as much.
    np.testing.assert_allclose(cycles(plane), got, atol=2e-4)


def test_a_blended_spot_softens_its_edge_by_the_smoothstep_of_the_spec():
    plane = grid(subdivisions=60, size=3.0)
    shiny = scenes.material("Shiny", ka=0.1, kd=0.7, ks=0.4, shininess=8, diffuse_color=(0.9, 0.7, 0.5))
    plane.data.materials.append(shiny)
    spot = scenes.point_light((0.1, -0.05, 1.2), name="Spot", kind="SPOT", color=(1, 0.9, 0.8), intensity=1.5)
    spot.data.spot_size = math.radians(60)
    spot.data.spot_blend = 0.5
    spot.rotation_euler = (math.radians(12), math.radians(-8), 0)  # tilted: its axis is read too
    scenes.camera((0.5, -3, 2))
    scene = bpy.context.scene
    scene.shading_models.attenuation = (1, 0.3, 0.2)
    scenes.update()
    select_only(plane)
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    got = colors(plane.data, "Gouraud")[:, :3]
    positions = [plane.matrix_world @ v.co for v in plane.data.vertices]
    up = Vector((0, 0, 1))
    # Where each vertex lies: outside the cone, in the blend band, inside it (S from the formula).
    axis = -(Euler(spot.rotation_euler).to_matrix() @ up)
    factors = np.array([
        scenes.spot_factor((p - spot.location).normalized().dot(axis), spot.data.spot_size, spot.data.spot_blend)
        for p in positions
    ])
    band = (factors > 0.02) & (factors < 0.98)
    assert band.sum() > 100 and (factors == 0).sum() > 100 and (factors == 1).sum() > 100
    expected = np.array([reference_color(scene, shiny, p, up) for p in positions])
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    # A hard cone (spot_blend read as 0) would be off by much more than the tolerance there.
    spot.data.spot_blend = 0.0
    hard = np.array([reference_color(scene, shiny, p, up) for p in positions])
    assert np.abs(hard[band] - got[band]).max() > 0.1


def test_an_area_light_is_lit_as_a_point_light_at_its_centre_and_said_so(capfd):
    sphere = scenes.uv_sphere(segments=24, rings=12)
    matte = scenes.material("Matte", ka=0.05, kd=0.8, ks=0.3, shininess=12)
    sphere.data.materials.append(matte)
    area = scenes.point_light((1.5, -1.0, 2.0), name="Area", kind="AREA", color=(0.8, 0.9, 1.0), intensity=2.0)
    area.data.size = 1.5
    area.rotation_euler = (0.7, 0.2, 0.4)  # an area light's facing plays no part
    scenes.camera((0, -5, 1))
    scene = bpy.context.scene
    scene.shading_models.attenuation = (1, 0.1, 0.05)
    scenes.update()
    select_only(sphere)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    assert "The area light 'Area' is lit as a point light at its centre" in capfd.readouterr().out
    point = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    point.data.color = (0.8, 0.9, 1.0)
    point.data.shading_models.intensity = 2.0
    placed = [(point, Matrix.Translation((1.5, -1.0, 2.0)))]
    normals, positions = scenes.face_average_normals(sphere)
    expected = np.array([reference_color(scene, matte, p, n, lights=placed) for p, n in zip(positions, normals, strict=True)])
    np.testing.assert_allclose(colors(sphere.data, "Gouraud")[:, :3], expected, rtol=1e-5, atol=1e-6)


# --- what read_lighting tells its callers: the lights' names, warnings, the viewer ------------


@pytest.fixture(scope="module")
def lights_module(installed):
    return installed("addon.blender.lights")


def read(lights_module):
    return lights_module.read_lighting(bpy.context.scene, bpy.context.view_layer, bpy.context.evaluated_depsgraph_get())


def test_the_lights_used_are_named_instances_with_their_instancer(lights_module):
    light("Lamp", (0, 0, 2))
    light("Off", (0, 0, 3)).hide_render = True
    rig = collection("Rig", linked=False)
    light("Bulb", (0, 0, 1), rig)
    instancer("Left", rig, (-1, 0, 1))
    instancer("Right", rig, (1, 0, 1))
    area = light("Panel", (0, 1, 2), kind="AREA")
    scenes.update()
    got = read(lights_module)
    assert sorted(got.light_names) == ["Lamp", "Left › Bulb", "Panel", "Right › Bulb"]
    positions = {name: tuple(round(x, 6) for x in lamp.position) for name, lamp in zip(got.light_names, got.lighting.lights, strict=True)}
    assert positions["Left › Bulb"] == (-1, 0, 2) and positions["Right › Bulb"] == (1, 0, 2)
    assert got.warnings == [f"The area light '{area.name}' is lit as a point light at its centre"]
    light("Panel 2", (0, 2, 2), kind="AREA")
    assert read(lights_module).warnings == ["The area lights 'Panel' and 'Panel 2' are lit as point lights at their centres"]


def test_no_light_enabled_for_render_is_said_so(lights_module):
    light("Off", (0, 0, 3)).hide_render = True
    got = read(lights_module)
    assert got.lighting.lights == () and got.light_names == []
    assert got.warnings == ["No lights enabled for render: ambient light only"]


def test_a_light_blender_does_not_evaluate_is_placed_by_its_transform_and_its_constraints_are_said_lost(capfd):
    plane = grid()
    white = scenes.cycles_white(plane)
    target = bpy.data.objects.new("Target", None)
    target.location = (3, 0, 0)
    bpy.context.scene.collection.objects.link(target)
    lamp = light("Lamp", (0.2, 0.1, 2.0))
    lamp.constraints.new("TRACK_TO").target = target  # rotates it: no matter for a point light
    lamp.hide_viewport = True
    select_only(plane)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    assert "The light 'Lamp' is hidden in the viewport (monitor icon), so Blender does not evaluate it" in capfd.readouterr().out
    placed = [(lamp, Matrix.Translation((0.2, 0.1, 2.0)))]
    up = Vector((0, 0, 1))
    expected = [reference_color(bpy.context.scene, white, plane.matrix_world @ v.co, up, lights=placed) for v in plane.data.vertices]
    np.testing.assert_allclose(colors(plane.data, "Gouraud")[:, :3], np.array(expected), rtol=1e-5, atol=1e-6)


def not_a_camera(kind):
    if kind == "EMPTY":
        obj = bpy.data.objects.new("Empty", None)
        bpy.context.scene.collection.objects.link(obj)
    else:
        obj = light("Light", (0, -5, 1))
    bpy.context.scene.camera = obj
    return obj


@pytest.mark.parametrize(("kind", "article"), [("EMPTY", "an"), ("LIGHT", "a")])
def test_a_scene_camera_that_is_not_a_camera_gives_no_viewer_and_says_why(lights_module, kind, article):
    obj = not_a_camera(kind)
    scenes.update()
    got = read(lights_module)
    assert got.lighting.viewer is None
    assert got.viewer_problem == f"The scene camera '{obj.name}' is {article} {kind}, not a camera"
    assert lights_module.missing_viewer_reason(bpy.context.scene) == got.viewer_problem
    bpy.context.scene.camera = None
    assert lights_module.missing_viewer_reason(bpy.context.scene) == "The scene has no camera"
    assert read(lights_module).viewer_problem == "The scene has no camera"
    scenes.camera()
    got = read(lights_module)
    assert got.viewer_problem is None and got.lighting.viewer is not None
    assert lights_module.missing_viewer_reason(bpy.context.scene) is None


def test_a_camera_hidden_with_the_monitor_icon_still_views_from_where_it_is(lights_module):
    cam = scenes.camera((1, -4, 2))
    cam.hide_viewport = True
    got = read(lights_module)
    assert got.lighting.viewer.position == pytest.approx((1, -4, 2), abs=1e-6)


def test_without_a_specular_term_a_scene_camera_that_is_not_a_camera_is_no_problem():
    sphere = scenes.uv_sphere()
    sphere.data.materials.append(scenes.material("Matte", ks=0.0))
    scenes.sun()
    not_a_camera("EMPTY")
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}


def test_a_specular_bake_through_a_scene_camera_that_is_not_a_camera_is_an_error_that_says_so():
    sphere = scenes.uv_sphere()
    scenes.sun()
    not_a_camera("EMPTY")
    select_only(sphere)
    with pytest.raises(RuntimeError, match="The scene camera 'Empty' is an EMPTY, not a camera"):
        bpy.ops.shading_models.bake(model="GOURAUD")
    assert "Gouraud" not in sphere.data.color_attributes


def test_the_preview_through_a_scene_camera_that_is_not_a_camera_is_an_error_that_says_so():
    sphere = scenes.uv_sphere()
    scenes.sun()
    not_a_camera("LIGHT")
    select_only(sphere)
    with pytest.raises(RuntimeError, match="The scene camera 'Light' is a LIGHT, not a camera"):
        bpy.ops.shading_models.preview(resolution=32)


@pytest.mark.parametrize("kind", ["POINT", "SPOT"])
def test_point_and_spot_lights_are_pi_times_cycles_diffuse_direct(kind):
    """Il = P/(4π), attenuation (0, 0, 1): π × Cycles' DIFFUSE/DIRECT bake is the spec's
    diffuse term wherever d > 1 (facts.md); the spot's cone and smoothstep blend included."""
    plane = grid(subdivisions=40, size=4.0)
    scenes.cycles_white(plane)
    bpy.context.scene.shading_models.attenuation = (0, 0, 1)
    lamp = light("Lamp", (0.3, -0.2, 1.6), kind=kind)
    if kind == "SPOT":
        lamp.data.spot_size, lamp.data.spot_blend = math.radians(70), 0.4
        lamp.rotation_euler = (0.25, -0.15, 0.0)  # the cone's edge and blend band cross the plane
    select_only(plane)
    assert bpy.ops.shading_models.bake(model="GOURAUD", normal_source="MESH") == {"FINISHED"}
    ours = colors(plane.data, "Gouraud")[:, :3]
    theirs = cycles(plane)
    difference = np.abs(ours - theirs)
    print(f"[{kind}] π×Cycles vs ours at {len(ours)} vertices: median {np.median(difference):.2g}, "
          f"p99 {np.percentile(difference, 99):.2g}, max {difference.max():.2g}; lit {np.mean(ours[:, 0] > 1e-4):.0%}")
    assert 0.1 < np.mean(ours[:, 0] > 1e-4) < 1.0 if kind == "SPOT" else np.all(ours > 0)
    np.testing.assert_allclose(ours, theirs, atol=2e-4)


def test_a_light_seen_by_one_kind_of_ray_only_is_counted_and_said(capfd):
    plane = grid()
    scenes.cycles_white(plane)
    lamp = light("Lamp", (0.4, -0.3, 2.2))
    lamp.visible_diffuse = False
    select_only(plane)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    out = capfd.readouterr().out
    assert "'Lamp': Diffuse or Glossy ray visibility is off, so Cycles lights only the other term" in out
    assert "Lit by 1 light: 'Lamp'" in out


@pytest.mark.parametrize("scale", [(1.0, 1.0, 1.0), (2.5, 1.0, 1.0), (0.6, 1.8, 1.3)], ids=["round", "wide", "skewed"])
def test_a_spot_cone_is_the_one_cycles_bakes_with_when_its_object_is_scaled(scale):
    """Cycles measures the spot's angle in the light's unscaled frame: a non-uniform object
    scale stretches the cone into an ellipse."""
    plane = grid(subdivisions=48, size=4.0)
    scenes.cycles_white(plane)
    bpy.context.scene.shading_models.attenuation = (0, 0, 1)
    spot = light("Spot", (0.2, -0.1, 2.0), kind="SPOT")
    spot.data.spot_size = 0.8
    spot.data.spot_blend = 0.6
    spot.rotation_euler = (0.2, -0.1, 0.5)
    spot.scale = scale
    select_only(plane)
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    got = colors(plane.data, "Gouraud")[:, :3]
    lit = np.count_nonzero(got[:, 0] > 1e-3)
    assert 50 < lit < len(got) - 50, "the cone's edge crosses the plane"
    np.testing.assert_allclose(cycles(plane), got, atol=2e-4)


# --- Blender's own light rules on saved files: light linking, background sets ----------------------

# In a fresh process on the saved file: each named object's GOURAUD bake by the add-on (the
# operator's report too), and π × Cycles' DIFFUSE/DIRECT vertex bake of it, one light at a
# time (the others at energy 0, their visibility untouched: one Cycles sample picks one
# light, facts.md), summed; both as lists per object, and per light for Cycles.
BAKE_AND_CYCLES = """
import math
def colours(mesh, name):
    attribute = mesh.color_attributes[name]
    out = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", out)
    return out.reshape(-1, 4)[:, :3]
scene = bpy.context.scene
objects = [bpy.data.objects[name] for name in values["objects"]]
select_only(*objects)
import io, contextlib
log = io.StringIO()
with contextlib.redirect_stdout(log):
    assert bpy.ops.shading_models.bake(model="GOURAUD", normal_source="MESH") == {"FINISHED"}
ours = {obj.name: colours(obj.data, "Gouraud").tolist() for obj in objects}
lamps = [obj for obj in bpy.data.objects if obj.type == "LIGHT"]
energies = {lamp.name: lamp.data.energy for lamp in lamps}
scene.render.engine = "CYCLES"
scene.cycles.device, scene.cycles.samples = "CPU", 1
cycles = {obj.name: {} for obj in objects}
for lamp in lamps:
    for other in lamps:
        other.data.energy = energies[other.name] if other == lamp else 0.0
    for obj in objects:
        select_only(obj)
        attributes = obj.data.color_attributes
        attributes.active_color = attributes.new("Cycles " + lamp.name, "FLOAT_COLOR", "POINT")
        assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS") == {"FINISHED"}
        cycles[obj.name][lamp.name] = (math.pi * colours(obj.data, "Cycles " + lamp.name)).tolist()
result({"ours": ours, "cycles": cycles, "log": log.getvalue()})
"""


def white_grid(name, location):
    plane = grid(subdivisions=6)
    plane.name, plane.location = name, location
    scenes.cycles_white(plane)
    return plane


def compare_with_cycles(extension, path, names, expected_lit) -> dict:
    """Bake ``names`` in a fresh process on ``path``; assert that the add-on equals the sum of
    Cycles' lights for each, and that each object is lit by exactly the lights of
    ``expected_lit`` (name → light names); returns the fresh process's result."""
    got = in_fresh_process(extension, path, BAKE_AND_CYCLES, objects=names)
    for name in names:
        ours = np.array(got["ours"][name])
        per_light = {light: np.array(values) for light, values in got["cycles"][name].items()}
        lit = sorted(light for light, values in per_light.items() if values.max() > 1e-3)
        assert lit == sorted(expected_lit[name]), f"Cycles lights '{name}' with {lit}"
        difference = np.abs(ours - sum(per_light.values())).max()
        print(f"{name}: lit by {lit}, max |ours − Σ π·Cycles| = {difference:.2g} (of {ours.max():.3f})")
        assert difference < 2e-4
    return got


def test_light_linking_lights_each_object_with_the_lights_cycles_lights_it_with(tmp_path, extension):
    """A shot with light linking (Blender 4.0+: Object → Light Linking), saved: 'Key' lights
    only what its receiver collection includes (the child collection 'Props', included,
    holds 'Crate' and 'Hero'; 'Hero' is also in it directly, excluded, and that entry
    wins); 'Fill's collection only excludes ('Crate'), so it lights everything else; 'Rim'
    has none. Each object's bake equals Cycles' sum of the lights that light it (before:
    every light lit every object); the bake says which light leaves out which object."""
    bpy.context.scene.shading_models.attenuation = (0, 0, 1)
    hero, crate, extra = (white_grid(n, (x, 0, 0)) for n, x in (("Hero", -2.5), ("Crate", 0.0), ("Extra", 2.5)))
    key, fill = light("Key", (-1.5, -1.0, 2.5)), light("Fill", (1.5, 1.0, 2.0))
    light("Rim", (0, 2.0, 3.0))
    props = bpy.data.collections.new("Props")  # outside the scene, as Blender makes them
    props.objects.link(crate)
    props.objects.link(hero)
    receivers = bpy.data.collections.new("Key Receivers")
    receivers.children.link(props)
    receivers.objects.link(hero)
    receivers.collection_children[0].light_linking.link_state = "INCLUDE"
    receivers.collection_objects[0].light_linking.link_state = "EXCLUDE"  # 'Hero' itself
    key.light_linking.receiver_collection = receivers
    fill.light_linking.receiver_collection = bpy.data.collections.new("Fill Receivers")
    fill.light_linking.receiver_collection.objects.link(crate)
    fill.light_linking.receiver_collection.collection_objects[0].light_linking.link_state = "EXCLUDE"
    key.light_linking.blocker_collection = props  # shadows: read, not applied yet
    path = tmp_path / "linked lights.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    got = compare_with_cycles(extension, path, ["Hero", "Crate", "Extra"], {
        "Hero": ["Fill", "Rim"], "Crate": ["Key", "Rim"], "Extra": ["Fill", "Rim"],
    })
    assert "Light linking: 'Key' does not light 'Hero', 'Extra'" in got["log"]
    assert "Light linking: 'Fill' does not light 'Crate'" in got["log"]


def test_light_linking_is_read_into_each_lights_data_with_its_blockers_for_shadows(lights_module):
    hero = white_grid("Hero", (0, 0, 0))
    other = white_grid("Other", (3, 0, 0))
    key = light("Key", (0, 0, 3))
    blockers = bpy.data.collections.new("Blockers")
    blockers.objects.link(other)
    blockers.collection_objects[0].light_linking.link_state = "EXCLUDE"
    key.light_linking.blocker_collection = blockers
    (links,) = lights_module.read_lighting(bpy.context.scene, bpy.context.view_layer, bpy.context.evaluated_depsgraph_get()).links
    assert links.receivers is None and links.lights(hero) and links.lights(other)
    assert links.blocked_by(hero) and not links.blocked_by(other)


def test_the_lights_of_background_sets_light_the_bake_as_in_cycles(tmp_path, extension):
    """A shot whose lights live in a background set (Scene → Background Scene), whose own
    set has another: both light the bake as Cycles does (before: ambient only, "No lights
    enabled for render"). The set renders through its view layer for rendering: a
    collection excluded only from its other layer still counts; a light disabled for
    render in a set does not."""
    bpy.context.scene.shading_models.attenuation = (0, 0, 1)
    white_grid("Hero", (0, 0, 0))
    lighting, environment = bpy.data.scenes.new("Lighting"), bpy.data.scenes.new("Environment")
    bpy.context.scene.background_set = lighting
    lighting.background_set = environment
    rig = bpy.data.collections.new("Rig")
    lighting.collection.children.link(rig)
    light("Key", (-1.0, -1.0, 2.5), rig)
    light("Off", (1.0, 1.0, 2.0), lighting.collection).hide_render = True
    light("Sky", (1.0, -1.5, 3.0), environment.collection)
    lighting.view_layers.new("Matte").layer_collection.children["Rig"].exclude = True
    path = tmp_path / "shot with sets.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    got = compare_with_cycles(extension, path, ["Hero"], {"Hero": ["Key", "Sky"]})
    assert "No lights enabled" not in got["log"]
    assert "Lit by 2 lights: 'Lighting › Key', 'Environment › Sky'" in got["log"]


# --- lights instanced by vertices, particles and Geometry Nodes ---------------------------------


def holder(name):
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0, 0, 2.5))
    obj = bpy.context.object
    obj.name = name
    return obj


def by_vertices():
    """Instancing → Vertices of a plane, its child light: one light per vertex, the child
    itself not rendered."""
    plane = holder("Holder")
    plane.instance_type = "VERTS"
    plane.show_instancer_for_render = False  # else the plane shadows the lights at its corners in Cycles
    light("Lamp", (0, 0, 0)).parent = plane
    return "Holder › Lamp"


def by_particles():
    """Hair particles rendering a light object (the light itself disabled for render)."""
    emitter = holder("Emitter")
    lamp = light("Lamp", (5, 5, -50))
    lamp.hide_render = True
    settings = emitter.modifiers.new("Hair", "PARTICLE_SYSTEM").particle_system.settings
    settings.type, settings.count, settings.hair_length = "HAIR", 4, 0.01
    settings.render_type, settings.instance_object, settings.particle_size = "OBJECT", lamp, 1.0
    emitter.show_instancer_for_render = False
    return "Emitter › Lamp"


def by_geometry_nodes():
    """Instance on Points of an Object Info (the light) on the plane's vertices."""
    plane = holder("Scatter")
    lamp = light("Lamp", (5, 5, -50))
    lamp.hide_render = True
    tree = bpy.data.node_groups.new("Lights on points", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    group_in, group_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    points, instance = tree.nodes.new("GeometryNodeMeshToPoints"), tree.nodes.new("GeometryNodeInstanceOnPoints")
    info = tree.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = lamp
    info.inputs["As Instance"].default_value = True
    tree.links.new(group_in.outputs[0], points.inputs["Mesh"])
    tree.links.new(points.outputs[0], instance.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], instance.inputs["Instance"])
    tree.links.new(instance.outputs[0], group_out.inputs[0])
    plane.modifiers.new("Lights", "NODES").node_group = tree
    plane.visible_camera = False
    return "Scatter › Lamp"


@pytest.mark.parametrize("case", [by_vertices, by_particles, by_geometry_nodes], ids=lambda case: case.__name__)
def test_lights_instanced_by_vertices_particles_and_geometry_nodes_light_as_in_cycles(case, capfd):
    """A stranger's pass found these dropped ("No lights enabled for render", 0 against
    Cycles' 0.57), or, for vertex instancing, the child lit from where it stands instead of
    its four instances."""
    plane = grid()
    white = scenes.cycles_white(plane)
    bpy.context.scene.shading_models.attenuation = (0, 0, 1)
    name = case()
    select_only(plane)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}
    out = capfd.readouterr().out
    assert f"Lit by 4 lights: '{name} 1', '{name} 2', '{name} 3', '{name} 4'" in out
    got = colors(plane.data, "Gouraud")[:, :3]
    # The spec's equation with a light at each instance Blender's depsgraph holds.
    depsgraph = bpy.context.evaluated_depsgraph_get()
    placed = [(instance.object.original, instance.matrix_world.copy()) for instance in depsgraph.object_instances
              if instance.is_instance and instance.object.type == "LIGHT"]
    assert len(placed) == 4
    up = Vector((0, 0, 1))
    expected = np.array([reference_color(bpy.context.scene, white, plane.matrix_world @ v.co, up, lights=placed)
                         for v in plane.data.vertices])
    assert expected.min() > 0.05
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    # Cycles lights it so (four lights: 256 samples, within their noise, 1.1e-3 measured).
    np.testing.assert_allclose(cycles(plane, samples=256), got, atol=4e-3)


def test_a_scatter_without_lights_is_not_walked_instance_by_instance(lights_module, monkeypatch):
    """Reading the depsgraph's instances costs ~2 µs each: a Geometry Nodes scatter that
    instances no light is judged by its tree, and its instances are never read."""
    by_geometry_nodes()
    tree = bpy.data.node_groups["Lights on points"]
    tree.nodes["Object Info"].inputs["Object"].default_value = scenes.uv_sphere()
    walked = []
    real = lights_module.instanced_lights
    monkeypatch.setattr(lights_module, "instanced_lights", lambda *a: walked.append(1) or real(*a))
    read(lights_module)
    assert walked == []
