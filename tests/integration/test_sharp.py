"""``respect_sharp``: FACE_AVERAGE within each smooth fan, as Blender's own normals split.

Expectations: the spec's equation written out (``scenes.reference_color``) with the face
normals, or with Blender's own ``corner_normals`` (angle-weighted, like ANGLE).
"""

import importlib

import bpy
import numpy as np
import pytest

import scenes
from scenes import colors, reference_color, select_only


def corner_points_and_normals(obj):
    """World position and Blender's own corner normal of every face corner."""
    mesh = obj.data
    matrix = obj.matrix_world
    normal_matrix = matrix.to_3x3().inverted().transposed()
    normals = [(normal_matrix @ c.vector).normalized() for c in mesh.corner_normals]
    points = [matrix @ mesh.vertices[loop.vertex_index].co for loop in mesh.loops]
    return points, normals


def lit(obj, ks=0.4, light=(0.4, -0.7, 0.6)):
    obj.data.materials.append(scenes.material("Clay", ka=0.1, kd=0.7, ks=ks, shininess=12))
    scenes.sun(light)
    scenes.camera((3.0, -5.0, 2.5))
    select_only(obj)
    return obj.data.materials[0]


def test_a_cube_with_flat_faces_bakes_as_a_cube(addon_module):
    cube = scenes.cube()
    assert not any(p.use_smooth for p in cube.data.polygons)  # Blender's cube is flat-shaded
    material = lit(cube)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Sharp", respect_sharp=True) == {"FINISHED"}
    attribute = cube.data.color_attributes["Sharp"]
    assert attribute.domain == "CORNER"
    got = colors(cube.data, "Sharp")[:, :3]
    scene = bpy.context.scene
    for poly in cube.data.polygons:
        for corner in poly.loop_indices:
            point = cube.matrix_world @ cube.data.vertices[cube.data.loops[corner].vertex_index].co
            expected = reference_color(scene, material, point, poly.normal)
            np.testing.assert_allclose(got[corner], expected, rtol=1e-5, atol=1e-6)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Averaged") == {"FINISHED"}  # off by default
    assert cube.data.color_attributes["Averaged"].domain == "POINT"


@pytest.mark.parametrize("weighting", ["ANGLE", "UNIFORM"])
def test_a_smooth_sphere_with_one_sharp_seam_splits_exactly_there(weighting):
    sphere = scenes.uv_sphere(segments=16, rings=8)
    mesh = sphere.data
    # The edges of one meridian, pole to pole: its ring vertices have two sharp edges each, which
    # cut their fans in two; a pole has one, which leaves its closed fan whole.
    on_seam = {v.index for v in mesh.vertices if abs(v.co.y) < 1e-6 and v.co.x > 1e-6}
    poles = {v.index for v in mesh.vertices if abs(v.co.x) < 1e-6 and abs(v.co.y) < 1e-6}
    assert len(on_seam) == 7 and len(poles) == 2
    for edge in mesh.edges:
        edge.use_edge_sharp = set(edge.vertices) <= on_seam | poles
    mesh.update()
    material = lit(sphere, light=(1.0, -0.5, 0.0))  # lights the whole seam, and its two sides differently
    result = bpy.ops.shading_models.bake(model="GOURAUD", name="Seam", respect_sharp=True, weighting=weighting)
    assert result == {"FINISHED"}
    got = colors(mesh, "Seam")[:, :3]
    points, normals = corner_points_and_normals(sphere)
    scene = bpy.context.scene
    corner_vertex = np.array([loop.vertex_index for loop in mesh.loops])
    seam_corners = np.isin(corner_vertex, sorted(on_seam))
    for vertex in range(len(mesh.vertices)):
        values = got[corner_vertex == vertex]
        spread = np.abs(values - values[0]).max()
        if vertex in on_seam:
            assert spread > 1e-3, f"vertex {vertex} on the seam keeps one colour"
        else:
            assert spread < 1e-6, f"vertex {vertex} off the seam is split"
    assert seam_corners.sum() == 7 * 4
    if weighting == "ANGLE":  # Blender's own split normals are angle-weighted: equal at every corner
        for corner in range(len(points)):
            expected = reference_color(scene, material, points[corner], normals[corner])
            np.testing.assert_allclose(got[corner], expected, rtol=1e-5, atol=2e-6)


def sharp_by_angle(obj, angle):
    """A Geometry Nodes modifier marking edges sharper than ``angle`` sharp (Blender's Smooth by
    Angle, built here: its asset does not load in background mode on 4.5)."""
    bpy.ops.object.shade_smooth()
    tree = bpy.data.node_groups.new("Sharp by angle", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    group_in, group_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    edge_angle, compare = tree.nodes.new("GeometryNodeInputMeshEdgeAngle"), tree.nodes.new("FunctionNodeCompare")
    compare.data_type, compare.operation = "FLOAT", "GREATER_THAN"
    compare.inputs[1].default_value = angle
    smooth = tree.nodes.new("GeometryNodeSetShadeSmooth")
    smooth.domain = "EDGE"
    smooth.inputs["Shade Smooth"].default_value = False
    tree.links.new(edge_angle.outputs["Unsigned Angle"], compare.inputs[0])
    tree.links.new(compare.outputs[0], smooth.inputs["Selection"])
    tree.links.new(group_in.outputs[0], smooth.inputs["Geometry"])
    tree.links.new(smooth.outputs["Geometry"], group_out.inputs[0])
    obj.modifiers.new("Sharp by angle", "NODES").node_group = tree


def test_sharp_edges_a_modifier_sets_are_respected_as_blenders_normals(addon_module):
    bpy.ops.mesh.primitive_monkey_add()
    monkey = bpy.context.object
    sharp_by_angle(monkey, 0.6)
    material = lit(monkey, ks=0.0)
    result = bpy.ops.shading_models.bake(model="GOURAUD", name="Auto", respect_sharp=True, weighting="ANGLE")
    assert result == {"FINISHED"}
    evaluated = monkey.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert evaluated.data.attributes.get("sharp_edge") is not None
    got = colors(monkey.data, "Auto")[:, :3]
    points, normals = corner_points_and_normals(evaluated)
    scene = bpy.context.scene
    worst = max(
        float(np.abs(got[c] - np.array(reference_color(scene, material, points[c], normals[c]))).max())
        for c in range(len(points))
    )
    assert worst < 5e-5  # Blender's float32 normals of Suzanne's tiniest faces differ by up to 4.2e-5


def test_the_preview_of_a_flat_cube_with_respect_sharp_shades_phong_as_flat(addon_module):
    cube = scenes.cube()
    cube.rotation_euler = (0.5, 0.3, 0.2)
    lit(cube)
    camera = bpy.context.scene.camera
    camera.data.type = "ORTHO"  # V is one vector: Phong on a plane with one normal is constant
    render = bpy.context.scene.render
    render.resolution_x = render.resolution_y = 100
    preview = importlib.import_module(addon_module.__name__ + ".addon.targets.preview")
    base = importlib.import_module(addon_module.__name__ + ".addon.targets.base")
    surface = importlib.import_module(addon_module.__name__ + ".addon.surface")

    def tiles(respect_sharp):
        options = preview.PreviewOptions(
            models=("FLAT", "PHONG"), resolution=64, samples=1, respect_sharp=respect_sharp
        )
        return base.finish(preview.render(surface.gather(bpy.context, [cube]), options)).tiles

    sharp = tiles(True)
    assert sharp["PHONG"][..., 3].sum() > 500
    np.testing.assert_allclose(sharp["PHONG"], sharp["FLAT"], atol=2e-6)
    averaged = tiles(False)
    assert np.abs(averaged["PHONG"] - averaged["FLAT"]).max() > 0.05
    assert bpy.ops.shading_models.preview(models={"PHONG"}, resolution=64, respect_sharp=True) == {"FINISHED"}


def test_the_command_line_takes_respect_sharp(addon_module, tmp_path):
    cli = importlib.import_module(addon_module.__name__ + ".addon.cli")
    cube = scenes.cube()
    lit(cube)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "cube.blend"))
    assert cli.main(["bake", "--model", "GOURAUD", "--name", "Cli", "--respect-sharp"]) == 0
    assert bpy.data.objects["Cube"].data.color_attributes["Cli"].domain == "CORNER"
    assert cli.main(["bake", "--model", "GOURAUD", "--name", "Cli Off", "--no-respect-sharp"]) == 0
    assert bpy.data.objects["Cube"].data.color_attributes["Cli Off"].domain == "POINT"


def test_the_mesh_own_normals_ignore_respect_sharp():
    cube = scenes.cube()
    lit(cube, ks=0.0)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Mesh", normal_source="MESH") == {"FINISHED"}
    both = bpy.ops.shading_models.bake(model="GOURAUD", name="Both", normal_source="MESH", respect_sharp=True)
    assert both == {"FINISHED"}
    np.testing.assert_array_equal(colors(cube.data, "Mesh"), colors(cube.data, "Both"))
