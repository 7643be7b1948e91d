"""The speed parts of issue #14 in real Blender: Blender's own ANGLE normals where they are
the spec's (and the numpy path where they are not), bakes that are the same on one thread
and on several, and the rasterisation cache (served only for the same UVs and size,
cleared when a file is loaded)."""

import math
import re
import time
from pathlib import Path

import bpy
import numpy as np
import pytest

import scenes
from scenes import select_only

MESHES = Path("/work/shared/meshes")


def import_obj(name: str):
    bpy.ops.wm.obj_import(filepath=str(MESHES / name))
    obj = bpy.context.selected_objects[0]
    select_only(obj)
    return obj


def spec_and_blender(installed, obj):
    """The spec's ANGLE normals in numpy, and Blender's (None where it refuses them)."""
    surface, read = installed("addon.surface"), installed("addon.blender.scene")
    normals = installed("addon.shading.normals")
    mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    arrays = read.read_object(obj, mesh)
    spec, _ = normals.vertex_normals(arrays.mesh, "ANGLE", normals.face_normals(arrays.mesh), fallback=arrays.fallback_normals)
    return spec, surface.blender_angle_normals(arrays, mesh)


# Largest difference measured (bpy 5.0.1, 4.5.17): teapot 3.3e-5, fandisk 3.6e-5, spot 1.7e-5:
# float32 rounding (Blender computes in float32, the spec's path in float64).
@pytest.mark.parametrize("name", ["teapot.obj", "fandisk.obj", "spot.obj"])
def test_blenders_angle_normals_are_the_specs_on_real_meshes(installed, name):
    obj = import_obj(name)
    obj.rotation_euler = (0.3, -0.7, 1.1)
    obj.scale = (2.5, 2.5, 2.5)  # a similarity: angles kept
    bpy.context.view_layer.update()
    spec, blender = spec_and_blender(installed, obj)
    assert blender is not None
    difference = np.abs(blender - spec).max()
    print(f"{name}: Blender's ANGLE normals − the spec's: max {difference:.2g}")
    assert difference < 1e-4


def test_blenders_normals_of_a_mesh_with_custom_normals_are_not_used(installed):
    """beetle.obj (an OBJ with normals) has custom normals: Blender's cached polygon normals
    are then the mean of each face's custom corner normals, not its per-face ones
    (poly.normal, Newell's), and its vertex normals follow them, so the spec's numpy path
    is used. With the custom normals cleared, Blender's are the geometric ones again."""
    obj = import_obj("beetle.obj")
    mesh, read = obj.data, installed("addon.blender.scene")
    assert mesh.has_custom_normals
    cached = read.blender_face_normals(mesh)
    per_face = np.array([tuple(p.normal) for p in mesh.polygons])
    assert np.abs(cached - per_face).max() > 0.1
    corner = np.empty(len(mesh.loops) * 3, np.float32)
    mesh.corner_normals.foreach_get("vector", corner)
    mean = corner.reshape(-1, 3, 3).sum(axis=1)  # beetle is all triangles
    np.testing.assert_allclose(cached, mean / np.linalg.norm(mean, axis=1, keepdims=True), rtol=0, atol=1e-6)
    spec, blender = spec_and_blender(installed, obj)
    assert blender is None
    surface = installed("addon.surface")
    prepared = surface.prepare_surface(obj, surface.gather(bpy.context, [obj]), surface.NormalOptions(weighting="ANGLE"))
    np.testing.assert_array_equal(prepared.surface.vertex_normals, spec)
    with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj]):
        assert bpy.ops.mesh.customdata_custom_splitnormals_clear() == {"FINISHED"}
    assert not mesh.has_custom_normals
    spec, blender = spec_and_blender(installed, obj)
    assert blender is not None
    difference = np.abs(blender - spec).max()
    print(f"beetle.obj, custom normals cleared: Blender's ANGLE normals − the spec's: max {difference:.2g}")
    assert difference < 1e-3  # float32 rounding on small faces (docs/crosschecks.md)


def test_normals_set_by_geometry_nodes_take_the_numpy_path(installed):
    """Free normals from Geometry Nodes' Set Mesh Normal (a float custom_normal attribute on
    any domain) are custom normals too: the evaluated mesh says so and the spec's path is used."""
    obj = scenes.uv_sphere(segments=16, rings=8)
    group = bpy.data.node_groups.new("FreeNormals", "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    node = group.nodes.new("GeometryNodeSetMeshNormal")
    node.mode = "FREE"
    node.domain = "POINT"
    group.links.new(group.nodes.new("NodeGroupInput").outputs[0], node.inputs[0])
    group.links.new(node.outputs[0], group.nodes.new("NodeGroupOutput").inputs[0])
    assert spec_and_blender(installed, obj)[1] is not None
    obj.modifiers.new("Normals", "NODES").node_group = group
    bpy.context.view_layer.update()
    assert obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.has_custom_normals
    spec, blender = spec_and_blender(installed, obj)
    assert blender is None


def test_a_non_uniform_scale_or_a_zero_area_face_takes_the_numpy_path(installed):
    obj = scenes.uv_sphere(segments=16, rings=8)
    obj.scale = (1, 1, 3)  # angles change: Blender's object-space normals are not the world's
    bpy.context.view_layer.update()
    spec, blender = spec_and_blender(installed, obj)
    assert blender is None
    obj.scale = (1, 1, 1)
    bpy.context.view_layer.update()
    assert spec_and_blender(installed, obj)[1] is not None
    # A quad squashed to a segment: Blender gives it the normal (0, 0, 1) and a vote.
    mesh = obj.data
    face = next(p for p in mesh.polygons if p.loop_total == 4)
    a, b, c, d = (mesh.vertices[v] for v in face.vertices)
    c.co, d.co = b.co.copy(), a.co.copy()
    mesh.update()
    spec, blender = spec_and_blender(installed, obj)
    assert blender is None
    # ...and the bake, which then takes the numpy path, shades with the spec's normals.
    scenes.sun()
    scenes.camera()
    select_only(obj)
    assert bpy.ops.shading_models.bake(model="GOURAUD", weighting="ANGLE", name="A") == {"FINISHED"}
    surface = installed("addon.surface")
    prepared = surface.prepare_surface(obj, surface.gather(bpy.context, [obj]), surface.NormalOptions(weighting="ANGLE"))
    np.testing.assert_array_equal(prepared.surface.vertex_normals, spec)


@pytest.mark.parametrize("axes", ["identity", "rotated and scaled"])
def test_world_space_positions_and_normals_are_the_matrix_products(installed, axes):
    """An object whose axes are the world's (rotation and scale applied: the common case)
    takes a copy instead of the product; with a translation, and with any other matrix, both
    give ``P = M·p`` and ``N = normalize(M3⁻ᵀ·n)``."""
    read = installed("addon.blender.scene")
    rng = np.random.default_rng(7)
    points = rng.normal(size=(5000, 3)).astype(np.float32)
    normals = rng.normal(size=(5000, 3)).astype(np.float32)
    normals[0] = 0.0  # a zero normal stays zero
    matrix = np.eye(4)
    matrix[:3, 3] = (3.0, -2.0, 0.5)
    if axes != "identity":
        matrix[:3, :3] = np.array(((0.0, -2.0, 0.0), (2.0, 0.0, 0.0), (0.0, 0.0, 3.0)))
    expected = points.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    np.testing.assert_allclose(read.to_world(points, matrix), expected, rtol=0, atol=1e-12)
    world = normals.astype(np.float64) @ np.linalg.inv(matrix[:3, :3])  # rows: (M3⁻ᵀ·n)ᵀ
    length = np.linalg.norm(world, axis=1, keepdims=True)
    expected_normals = np.divide(world, length, out=np.zeros_like(world), where=length > 0)
    np.testing.assert_allclose(read.normals_to_world(normals, matrix), expected_normals, rtol=0, atol=1e-15)


def test_a_sliver_takes_the_numpy_path(installed):
    """A sliver (sine 1e-7: zero-area by the spec's test, not exactly so) has a float32 normal
    and a vote weighted by an angle near π at its middle vertex in Blender, none in the spec:
    Blender's normals are refused (they were 0.16 off the spec's at that vertex)."""
    fan = [(0.0, 0.0, 0.0)] + [(math.cos(a), math.sin(a), -0.3) for a in np.arange(6) * math.pi / 3]
    mesh = bpy.data.meshes.new("Sliver")
    mesh.from_pydata(fan + [(-1.0, 0.0, 0.0), (1.0, 2e-7, 1e-7)], [], [(0, 1 + k, 1 + (k + 1) % 6) for k in range(6)] + [(7, 0, 8)])
    obj = bpy.data.objects.new("Sliver", mesh)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    spec, blender = spec_and_blender(installed, obj)
    assert blender is None
    read, normals = installed("addon.blender.scene"), installed("addon.shading.normals")
    arrays = read.read_object(obj, obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data)
    assert normals.face_normals(arrays.mesh).valid.tolist() == [True] * 6 + [False]
    blender_own = read.normals_to_world(read.blender_vertex_normals(mesh), arrays.matrix)
    assert np.abs(blender_own[0] - spec[0]).max() > 0.1  # what using them would have cost


def bake_vertex(obj, threads, **options):
    select_only(obj)
    assert bpy.ops.shading_models.bake(threads=threads, name=f"T{threads}", **options) == {"FINISHED"}
    return scenes.colors(obj.data, f"T{threads}")


def bake_image(obj, threads, **options):
    select_only(obj)
    name = f"I{threads}_{options.get('model')}"
    assert bpy.ops.shading_models.bake(target="IMAGE", threads=threads, name=name, margin=4, **options) == {"FINISHED"}
    return scenes.image_pixels(name)


@pytest.mark.parametrize("weighting", ["UNIFORM", "ANGLE"])
def test_colour_bakes_are_the_same_on_one_thread_and_on_several(weighting):
    obj = scenes.uv_sphere(segments=96, rings=64)
    scenes.sun()
    scenes.point_light((1.5, -1, 2))
    scenes.camera()
    one = bake_vertex(obj, 1, model="GOURAUD", weighting=weighting)
    for threads in (2, 4):
        np.testing.assert_array_equal(bake_vertex(obj, threads, model="GOURAUD", weighting=weighting), one)
    assert one.std() > 0.05  # lit, not blank


@pytest.mark.parametrize("model", ["PHONG", "FAST_PHONG", "GOURAUD", "FLAT"])
def test_image_bakes_are_the_same_on_one_thread_and_on_several(installed, model):
    obj = import_obj("spot.obj")
    scenes.sun()
    scenes.point_light((1.5, -1, 2))
    scenes.camera()
    installed("addon.shading.raster_cache").clear()
    one = bake_image(obj, 1, model=model, resolution=384)
    installed("addon.shading.raster_cache").clear()  # cold again: the threads rasterise too
    for threads in (2, 3):
        np.testing.assert_array_equal(bake_image(obj, threads, model=model, resolution=384), one)
    assert (one[..., 3] > 0).mean() > 0.3  # spot's UV islands cover much of the image


def test_the_raster_cache_serves_the_same_uvs_and_size_only_and_is_cleared_on_load(installed):
    cache = installed("addon.shading.raster_cache")
    cache.clear()
    obj = import_obj("spot.obj")
    scenes.sun()
    scenes.camera()
    cold = bake_image(obj, 0, model="PHONG", resolution=256)
    assert cache.stats == {"hits": 0, "misses": 1} and cache.entries() == 1
    warm = bake_image(obj, 0, model="PHONG", resolution=256)
    assert cache.stats["hits"] == 1
    np.testing.assert_array_equal(warm, cold)
    # Another size, or a moved UV: a new layout, never the stored one.
    bake_image(obj, 0, model="PHONG", resolution=128)
    assert cache.stats == {"hits": 1, "misses": 2}
    uv = obj.data.uv_layers.active.data[0]
    uv.uv = (uv.uv[0] + 0.01, uv.uv[1])
    moved = bake_image(obj, 0, model="PHONG", resolution=256)
    assert cache.stats == {"hits": 1, "misses": 3} and cache.entries() == 3
    cache.clear()
    np.testing.assert_array_equal(bake_image(obj, 0, model="PHONG", resolution=256), moved)  # what a cold bake gives
    assert cache.stats == {"hits": 0, "misses": 1}
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # a file loaded: its meshes are gone
    assert cache.entries() == 0


def test_a_negative_thread_count_is_refused(installed):
    surface, errors = installed("addon.surface"), installed("addon.errors")
    with pytest.raises(errors.BakeError, match="threads"):
        surface.BakeOptions(threads=-1)
    assert surface.BakeOptions(threads=2).threads == 2


# --- honest timings: a bake reports the wall time the user waited for (issue #24) ---------------


def reported_seconds(lines) -> float:
    """The seconds in a bake's 'Baked …' report line (', 0.42 s)' or '…, 0.42 s; saved …')."""
    baked = [text for level, text in lines if level == "INFO" and text.startswith("Baked ")]
    assert len(baked) == 1, lines
    found = re.findall(r"(\d+\.\d\d) s\b", baked[0])
    assert found, baked[0]
    return float(found[-1])


def timed_run(installed, target, objects, options):
    base, surface = installed("addon.targets.base"), installed("addon.surface")
    inputs = surface.gather(bpy.context, objects)
    started = time.perf_counter()
    results = base.run(target.TARGET, inputs, options)
    return results, time.perf_counter() - started


@pytest.mark.parametrize("kind", ["IMAGE", "VERTEX_COLORS"])
def test_a_bake_of_several_objects_reports_its_own_wall_time(installed, kind):
    """Three objects into three images (or attributes): each object waits while the others
    are shaded, and every one is written at the end. The report says how long the bake took,
    not the sum of the objects' clocks (which counted each one's wait: 1.6–2.4× the bake)."""
    objects = []
    for k in range(3):  # 301² vertices each, with a UV map: enough work that the clocks' waits show
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=300, y_subdivisions=300, size=2.0, location=(3 * k, 0, 0))
        objects.append(bpy.context.object)
    scenes.sun()
    scenes.camera(location=(3, -9, 3), look_at=(3, 0, 0))
    installed("addon.shading.raster_cache").clear()
    if kind == "IMAGE":
        target = installed("addon.targets.image")
        options = target.ImageOptions(model="PHONG", resolution=512)
    else:
        target = installed("addon.targets.attribute")
        options = target.AttributeOptions(model="GOURAUD")
    results, wall = timed_run(installed, target, objects, options)
    reported = reported_seconds(target.TARGET.reports(results, options))
    per_object = results if kind == "IMAGE" else results.results
    assert len(per_object) == 3
    print(f"{kind}: reported {reported:.3f} s, wall {wall:.3f} s, objects' stages {sum(r.seconds for r in per_object):.3f} s")
    assert reported <= wall + 0.01  # the report rounds to 0.01 s
    assert reported >= 0.9 * wall - 0.01  # and it is the bake's time, not a part of it
    assert sum(r.seconds for r in per_object) <= wall + 0.01  # each object's stages: its own work only


# --- memory estimates (issue #24): the layout the cache cannot keep, the domain a bake writes ----


def test_the_uv_area_of_faces_is_that_of_their_triangles(installed):
    memory, images, read = (installed(n) for n in ("addon.targets.memory", "addon.blender.images", "addon.blender.scene"))
    obj = scenes.uv_sphere(segments=48, rings=24)
    mesh = obj.data
    uv = images.corner_uvs(mesh, mesh.uv_layers.active.name)
    corners, _ = images.triangles(mesh)
    by_triangles = memory.triangle_texels(uv[corners], 1, 1).sum()
    assert memory.face_uv_area(uv, read.face_start_array(mesh)) == pytest.approx(by_triangles, rel=1e-12)
    assert 0.9 < by_triangles <= 1.0  # the sphere's unwrap nearly fills the UV square
    assert memory.covered_texels(uv[corners], 64, 32) == int(by_triangles * 64 * 32)
    assert memory.covered_texels(np.concatenate([uv[corners]] * 3), 64, 32) == 64 * 32  # overlaps: at most the image


def test_a_layout_is_counted_only_where_the_raster_cache_can_keep_it(installed):
    memory, cache = installed("addon.targets.memory"), installed("addon.shading.raster_cache")
    per_texel, bound = cache.LAYOUT_TEXEL_BYTES, cache.MAX_BYTES
    small, large = bound // per_texel // 4, bound // per_texel + 1
    assert memory.layout_bytes([small]) == per_texel * small
    assert memory.layout_bytes([large]) == 0  # never stored: no bake holds it
    assert memory.layout_bytes([small] * 5) == bound  # evicted past the bound
    both = memory.image_bake_bytes(4096 * 4096, [(True, False)], [None], [large])
    assert both < memory.image_bake_bytes(4096 * 4096, [(True, False)], [None], [small])


def test_a_colour_bake_is_estimated_for_the_domain_it_will_write(installed):
    attribute, memory = installed("addon.targets.attribute"), installed("addon.targets.memory")
    obj = scenes.uv_sphere()
    options = attribute.AttributeOptions
    assert attribute.surely_one_per_vertex(obj, options(model="GOURAUD"))
    assert attribute.surely_one_per_vertex(obj, options(model="PHONG"))
    assert not attribute.surely_one_per_vertex(obj, options(model="FLAT"))
    assert not attribute.surely_one_per_vertex(obj, options(model="GOURAUD", respect_sharp=True))
    assert not attribute.surely_one_per_vertex(obj, options(model="GOURAUD", normal_source="MESH"))
    obj.data.materials.append(scenes.material("One"))
    assert attribute.surely_one_per_vertex(obj, options(model="GOURAUD"))
    img = scenes.image("Checker", scenes.pattern(8, 8), kind="GENERATED")
    textured = scenes.textured_material("Textured", img)
    obj.data.materials[0] = textured
    assert not attribute.surely_one_per_vertex(obj, options(model="GOURAUD"))
    obj.data.materials[0] = bpy.data.materials["One"]
    obj.data.materials.append(scenes.material("Two"))
    assert not attribute.surely_one_per_vertex(obj, options(model="GOURAUD"))
    mesh = [(1_000_000, 4_000_000)]
    assert memory.attribute_bake_bytes(mesh, per_vertex=True) < memory.attribute_bake_bytes(mesh)
    assert memory.attribute_bake_bytes(mesh, 3) > memory.attribute_bake_bytes(mesh)  # split terms hold more colours
