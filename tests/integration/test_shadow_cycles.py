"""Cross-check against Cycles: shadows are π × Cycles' DIFFUSE/DIRECT bake with shadows on and
every light's radius 0, and ambient occlusion is Cycles' AO bake (issue 23).

Cycles at one sample picks one light per sample (facts.md), so a scene of several lights is
baked one light at a time (the others at energy 0) and the bakes are summed. Spot shadows
itself under a low sun; a ball shadows a floor under a sun and a point light. The figures
are printed (``pytest -s``) and written in docs/crosschecks.md.
"""

import math

import bpy
import numpy as np

import scenes
from cycles_bake import cycles_image_bake, report
from scenes import select_only

SPOT = "/work/shared/meshes/spot.obj"


def spot():
    """Spot, smooth, with Blender's own vertex normals (the OBJ's custom normals cleared), white."""
    bpy.ops.wm.obj_import(filepath=SPOT)
    obj = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = obj
    if obj.data.has_custom_normals:
        bpy.ops.mesh.customdata_custom_splitnormals_clear()
    bpy.ops.object.shade_smooth()
    scenes.cycles_white(obj)
    return obj


def hard_sun(direction):
    sun = scenes.sun(direction)
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    return sun


def cycles(samples=1):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.render.bake.margin = 0


def cycles_image(obj, size, bake_type="DIFFUSE"):
    """Cycles' bake of ``obj`` into a float image (DIFFUSE: its DIRECT pass); (size², 4)."""
    select_only(obj)
    return cycles_image_bake(obj, size, bake_type=bake_type)


def cycles_vertices(obj):
    attribute = obj.data.color_attributes.new("Cycles", "FLOAT_COLOR", "POINT")
    obj.data.color_attributes.active_color = attribute
    select_only(obj)
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS") == {"FINISHED"}
    values = scenes.colors(obj.data, "Cycles")[:, 0]
    obj.data.color_attributes.remove(obj.data.color_attributes["Cycles"])
    return values


def ours_image(name):
    image = bpy.data.images[name]
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(-1, 4)


def bake(obj, **options):
    select_only(obj)
    assert bpy.ops.shading_models.bake(normal_source="MESH", **options) == {"FINISHED"}


def test_spot_shadows_itself_as_cycles_shadows_it_texel_by_texel():
    # Cycles' Shadow Terminator geometry offset (default 0.1) lifts the shadow rays of smooth
    # triangles at grazing light (Hanika's terminator fix); the add-on casts the plain ray,
    # so Cycles' offset is 0 here. At its default 0.1, 428 of 32,183 texels differ, 421 lit
    # by Cycles and shadowed here, 339 of them where N·L < 0.1 (docs/crosschecks.md).
    obj = spot()
    obj.shadow_terminator_geometry_offset = 0.0
    hard_sun((0.8, -0.3, 0.35))
    cycles()
    size = 256
    bake(obj, model="PHONG", target="IMAGE", name="Shadows", resolution=size, margin=0, shadows=True)
    bake(obj, model="PHONG", target="IMAGE", name="Plain", resolution=size, margin=0)
    ours, plain, theirs = ours_image("Shadows"), ours_image("Plain"), cycles_image(obj, size)
    both = (ours[:, 3] == 1) & (theirs[:, 3] == 1)
    difference = np.abs(ours[both, 0] - math.pi * theirs[both, 0])
    shadowed = (plain[both, 0] > 1e-3) & (ours[both, 0] == 0.0)
    report("Spot PHONG 256² with shadows vs pi x Cycles (terminator offset 0)", difference)
    report("  the same bake without shadows", np.abs(plain[both, 0] - math.pi * theirs[both, 0]))
    print(f"  {shadowed.sum()} texels shadowed of {both.sum()}; {np.sum(difference > 1e-3)} differ by more than 1e-3")
    assert shadowed.mean() > 0.03, "Spot shadows itself"
    assert np.median(difference) < 2e-5 and np.percentile(difference, 99) < 1e-3
    assert np.mean(difference > 1e-3) < 1e-3  # single texels where a ray grazes an edge


def one_ring_differs(obj, state):
    """Per vertex: a vertex next to it (an edge away) has the other ``state``."""
    edges = np.empty(len(obj.data.edges) * 2, np.int32)
    obj.data.edges.foreach_get("vertices", edges)
    a, b = edges[0::2], edges[1::2]
    differs = np.zeros(len(state), bool)
    np.logical_or.at(differs, a, state[a] != state[b])
    np.logical_or.at(differs, b, state[a] != state[b])
    return differs


def test_spot_shadows_itself_as_cycles_shadows_it_at_the_vertices():
    # Cycles bakes a vertex colour per face corner, each corner's ray leaving its own
    # triangle, and averages them: at a shadow's edge some corners of a vertex are shadowed
    # and some are not, so Cycles gives a share where the add-on's one ray gives 0 or N·L.
    # Here at Cycles' default terminator offset (at 0 its corner rays shadow 112 vertices
    # at grazing light).
    obj = spot()
    hard_sun((0.8, -0.3, 0.35))
    cycles()
    bake(obj, model="GOURAUD", name="Shadows", shadows=True)
    bake(obj, model="GOURAUD", name="Plain")
    ours, plain = scenes.colors(obj.data, "Shadows")[:, 0], scenes.colors(obj.data, "Plain")[:, 0]
    theirs = math.pi * cycles_vertices(obj)
    difference = np.abs(ours - theirs)
    report("Spot GOURAUD vertex colours with shadows vs pi x Cycles", difference)
    off = difference > 1e-3
    at_edge = one_ring_differs(obj, ours > 0.0)
    print(f"  {np.sum((plain > 1e-3) & (ours == 0))} of {len(ours)} vertices shadowed; {off.sum()} differ by more "
          f"than 1e-3, {np.sum(off & at_edge)} of them next to a vertex with the other shadow")
    assert np.mean((plain > 1e-3) & (ours == 0)) > 0.03
    assert off.mean() < 0.01 and np.all(at_edge[off] | (plain[off] < 0.1))
    assert np.median(difference) < 1e-5 and np.percentile(difference[~off], 99) < 5e-4


def test_a_ball_shadows_the_floor_under_a_sun_and_a_point_light_as_cycles_does():
    floor = scenes.uv_plane("Floor", size=4.0, cuts=40)
    white = scenes.cycles_white(floor)
    ball = scenes.uv_sphere("Ball", segments=32, rings=16, location=(0.2, 0.1, 1.2), radius=0.6)
    ball.data.materials.append(white)
    sun = hard_sun((0.4, -0.3, 0.8))
    lamp = scenes.point_light((-1.0, 0.8, 2.5))
    lamp.data.shadow_soft_size = 0.0
    power = 200.0
    lamp.data.energy = power
    lamp.data.shading_models.intensity = power / (4.0 * math.pi)  # facts.md: Il = P/(4π) under (0, 0, 1)
    bpy.context.scene.shading_models.attenuation = (0.0, 0.0, 1.0)
    cycles()
    size = 128
    bake(floor, model="PHONG", target="IMAGE", name="Shadows", resolution=size, margin=0, shadows=True)
    bake(floor, model="PHONG", target="IMAGE", name="Plain", resolution=size, margin=0)
    bake(floor, model="GOURAUD", name="Shadows", shadows=True)
    ours, plain, vertices = ours_image("Shadows"), ours_image("Plain"), scenes.colors(floor.data, "Shadows")[:, 0]
    texels, at_vertices = np.zeros_like(ours), np.zeros(len(vertices))
    for light, energy in ((sun, 1.0), (lamp, power)):  # one light at a time, summed
        sun.data.energy, lamp.data.energy = (energy, 0.0) if light is sun else (0.0, energy)
        texels += cycles_image(floor, size)
        at_vertices += cycles_vertices(floor)
    both = (ours[:, 3] == 1) & (texels[:, 3] > 0)
    difference = np.abs(ours[both, 0] - math.pi * texels[both, 0])
    shadowed = np.mean(ours[both, 0] < plain[both, 0] - 1e-3)
    report("floor PHONG 128² under a ball, sun + point light, vs pi x Σ Cycles", difference)
    report("floor GOURAUD vertex colours, the same", np.abs(vertices - math.pi * at_vertices))
    print(f"  {100 * shadowed:.1f} % of the texels lose a light to the ball")
    assert shadowed > 0.05
    assert difference.max() < 2e-4 and np.abs(vertices - math.pi * at_vertices).max() < 5e-4


def test_ambient_occlusion_is_cycles_ao_bake():
    # The Occlusion term (A itself) with 256 rays against Cycles' AO bake at 1024 samples,
    # whose own noise at A = 0.9 is ±0.009 (one standard deviation), within the world's AO
    # distance.
    obj = spot()
    cycles(samples=1024)
    world = bpy.data.worlds.new("World")
    bpy.context.scene.world = world
    world.light_settings.distance = 0.5
    size = 128
    bake(obj, model="PHONG", target="IMAGE", name="Occlusion", resolution=size, margin=0, terms={"OCCLUSION"},
         ao_samples=256, ao_distance=0.5)
    ours, theirs = ours_image("Occlusion"), cycles_image(obj, size, "AO")
    both = (ours[:, 3] == 1) & (theirs[:, 3] == 1)
    signed = ours[both, 0] - theirs[both, 0]
    difference = np.abs(signed)
    report("Spot PHONG 128² Occlusion (256 rays) vs Cycles AO (1024 samples), distance 0.5", difference)
    print(f"  mean A {ours[both, 0].mean():.4f} against Cycles' {theirs[both, 0].mean():.4f}; mean difference "
          f"{signed.mean():.4f}; {np.sum(difference > 0.2)} of {both.sum()} texels differ by more than 0.2")
    assert ours[both, 0].min() < 0.5 and np.mean(ours[both, 0] < 0.95) > 0.1, "occlusion shows"
    assert np.median(difference) < 0.012 and np.percentile(difference, 99) < 0.07
    assert abs(signed.mean()) < 0.005 and np.mean(difference > 0.2) < 2e-3
