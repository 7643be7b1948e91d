"""``shading_models.bake`` on real meshes, compared with a plain evaluation of the spec."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from scenes import colors, reference_color, select_only


def test_gouraud_on_a_multi_material_multi_object_scene_matches_the_spec():
    red = scenes.material("Red", ka=0.1, kd=0.7, ks=0.4, shininess=20, diffuse_color=(0.9, 0.1, 0.1))
    blue = scenes.material("Blue", ka=0.3, kd=0.5, ks=0.6, shininess=5, diffuse_color=(0.1, 0.2, 0.9), specular_model="BLINN")
    cube = scenes.cube(location=(-2, 0, 0))
    cube.data.materials.append(red)
    cube.data.materials.append(blue)
    cube.data.polygons[0].material_index = 1
    cube.data.polygons[3].material_index = 1
    sphere = scenes.uv_sphere(location=(2, 0, 0.5))
    sphere.scale = (1.0, 1.5, 0.8)
    sphere.rotation_euler = (0.3, 0.1, 0.7)
    sphere.data.materials.append(blue)
    scenes.point_light((0, -3, 4), color=(1, 0.9, 0.8), intensity=1.5)
    scenes.sun((0.5, -1, 0.3), color=(0.2, 0.3, 1.0), intensity=0.7)
    scenes.camera((1, -8, 3))
    scene = bpy.context.scene
    scene.shading_models.attenuation = (1.0, 0.05, 0.02)
    scene.shading_models.ambient_color = (0.5, 0.6, 1.0)
    scenes.update()
    select_only(cube, sphere)

    assert bpy.ops.shading_models.bake(model="GOURAUD") == {"FINISHED"}

    for obj, expected_domain in ((cube, "CORNER"), (sphere, "POINT")):
        mesh = obj.data
        attribute = mesh.color_attributes["Gouraud"]
        assert (attribute.domain, attribute.data_type) == (expected_domain, "FLOAT_COLOR")
        got = colors(mesh, "Gouraud")
        normals, positions = scenes.face_average_normals(obj)
        if expected_domain == "POINT":
            expected = [reference_color(scene, mesh.materials[0], positions[i], normals[i]) for i in range(len(mesh.vertices))]
        else:
            expected = []
            for poly in mesh.polygons:
                mat = mesh.materials[poly.material_index]
                for corner in poly.loop_indices:
                    v = mesh.loops[corner].vertex_index
                    expected.append(reference_color(scene, mat, positions[v], normals[v]))
        np.testing.assert_allclose(got[:, :3], np.array(expected), atol=2e-6, rtol=1e-5)
        np.testing.assert_array_equal(got[:, 3], 1.0)


def test_sphere_under_a_sun_obeys_lamberts_law_at_every_vertex():
    sphere = scenes.uv_sphere(segments=48, rings=24)
    sphere.data.materials.append(scenes.material("Matte", ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1)))
    direction = Vector((0.2, -0.5, 1.0)).normalized()
    scenes.sun(direction)
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD", weighting="ANGLE") == {"FINISHED"}
    got = colors(sphere.data, "Gouraud")[:, 0]
    # Blender's own vertex normals are angle-weighted too: an independent source of N.
    normals = np.array([v.normal for v in sphere.data.vertices])
    np.testing.assert_allclose(got, np.maximum(normals @ np.array(direction), 0.0), atol=1e-5)


def test_flat_gives_each_face_one_colour_lit_at_its_centroid():
    sphere = scenes.uv_sphere(segments=16, rings=8, smooth=False)
    sphere.location = (0.5, 0.2, 0)
    sphere.data.materials.append(scenes.material("Shiny", ka=0.1, kd=0.6, ks=0.5, shininess=12))
    scenes.point_light((2, -2, 3))
    scenes.camera((0, -5, 1))
    scenes.update()
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="FLAT") == {"FINISHED"}
    attribute = sphere.data.color_attributes["Flat"]
    assert attribute.domain == "CORNER"
    got = colors(sphere.data, "Flat")[:, :3]
    matrix = sphere.matrix_world
    for poly in sphere.data.polygons:
        corner_colors = got[list(poly.loop_indices)]
        assert np.all(corner_colors == corner_colors[0])
        centroid = matrix @ (sum((sphere.data.vertices[v].co for v in poly.vertices), Vector()) / poly.loop_total)
        expected = reference_color(bpy.context.scene, sphere.data.materials[0], centroid, poly.normal)
        np.testing.assert_allclose(corner_colors[0], expected, atol=2e-6, rtol=1e-5)


@pytest.mark.parametrize("model", ["PHONG", "FAST_PHONG"])
def test_per_pixel_models_on_vertex_colours_equal_gouraud_and_say_so(model, capfd):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    bpy.ops.shading_models.bake(model="GOURAUD")
    assert bpy.ops.shading_models.bake(model=model) == {"FINISHED"}
    name = "Phong" if model == "PHONG" else "Fast Phong"
    np.testing.assert_array_equal(colors(sphere.data, name), colors(sphere.data, "Gouraud"))
    assert "equals Gouraud" in capfd.readouterr().out


def test_byte_colours_are_clamped_and_srgb_encoded():
    sphere = scenes.uv_sphere()
    scenes.sun(intensity=3.0)  # over-exposed: values above 1 must clamp
    scenes.camera()
    select_only(sphere)
    bpy.ops.shading_models.bake(model="GOURAUD", name="Float")
    bpy.ops.shading_models.bake(model="GOURAUD", name="Bytes", color_type="BYTE_COLOR")
    linear = colors(sphere.data, "Float")[:, :3]
    assert linear.max() > 1.0
    assert sphere.data.color_attributes["Bytes"].data_type == "BYTE_COLOR"
    stored = colors(sphere.data, "Bytes", "color_srgb")[:, :3]
    c = np.clip(linear, 0, 1)
    encoded = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(stored, encoded, atol=0.5 / 255 + 1e-6)


def test_the_bake_becomes_the_active_and_render_colour_and_touches_nothing_else():
    sphere = scenes.uv_sphere()
    mesh = sphere.data
    mesh.color_attributes.new("Paint", "BYTE_COLOR", "POINT")
    mesh.attributes.new("weight", "FLOAT", "POINT")
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    bpy.ops.shading_models.bake(model="FLAT")
    before = scenes.attribute_snapshot(mesh)
    bpy.ops.shading_models.bake(model="GOURAUD", name="Flat")  # re-bake into the same name
    after = scenes.attribute_snapshot(mesh)
    changed = {name for name in before.keys() | after.keys() if before.get(name) != after.get(name)}
    assert changed == {"Flat"}
    assert mesh.color_attributes["Flat"].domain == "POINT"
    assert mesh.color_attributes.active_color_name == "Flat"
    assert mesh.color_attributes[mesh.color_attributes.render_color_index].name == "Flat"


def test_a_modifier_that_keeps_topology_is_baked_as_the_viewport_shows_it():
    sphere = scenes.uv_sphere()
    sphere.data.materials.append(scenes.material("Matte", ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1)))
    modifier = sphere.modifiers.new("Bend", "SIMPLE_DEFORM")
    modifier.deform_method = "TWIST"
    modifier.angle = 1.2
    scenes.sun((1, 0, 0))
    select_only(sphere)
    bpy.ops.shading_models.bake(model="GOURAUD")
    with_modifier = colors(sphere.data, "Gouraud")
    modifier.show_viewport = False
    bpy.ops.shading_models.bake(model="GOURAUD")
    without = colors(sphere.data, "Gouraud")
    assert np.abs(with_modifier - without).max() > 0.05


def test_mirrored_objects_keep_their_outward_normals():
    sphere = scenes.uv_sphere(smooth=False)
    sphere.scale = (-1, 1, 1)
    sphere.data.materials.append(scenes.material("Matte", ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1)))
    scenes.sun((1, 0, 0))
    scenes.update()
    select_only(sphere)
    bpy.ops.shading_models.bake(model="FLAT")
    got = colors(sphere.data, "Flat")[:, 0]
    matrix = sphere.matrix_world
    for poly in sphere.data.polygons:
        x = (matrix @ poly.center).x
        value = got[poly.loop_start]
        if x > 0.2:
            assert value > 0.1
        elif x < -0.2:
            assert value == 0.0


def test_edit_mode_geometry_is_baked_and_edit_mode_is_restored():
    import bmesh

    sphere = scenes.uv_sphere()
    sphere.data.materials.append(scenes.material("Matte", ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1)))
    scenes.sun((0, 0, 1))
    select_only(sphere)
    bpy.ops.object.mode_set(mode="EDIT")
    edit = bmesh.from_edit_mesh(sphere.data)
    for vert in edit.verts:
        vert.co.z *= 0.1  # squash: the top becomes flat and bright
    bmesh.update_edit_mesh(sphere.data)
    assert bpy.ops.shading_models.bake(model="FLAT") == {"FINISHED"}
    assert sphere.mode == "EDIT"
    bpy.ops.object.mode_set(mode="OBJECT")
    assert "Flat" in sphere.data.color_attributes
    got = colors(sphere.data, "Flat")[:, 0]
    top = [p.loop_start for p in sphere.data.polygons if p.center.z > 0.09 and abs(p.center.x) < 0.3 and abs(p.center.y) < 0.3]
    assert top and np.all(got[top] > 0.99)


def test_recompute_normals_writes_face_averaged_custom_normals():
    sphere = scenes.uv_sphere(segments=20, rings=10)
    sphere.scale = (1, 2, 0.5)
    scenes.update()
    select_only(sphere)
    for weighting in ("UNIFORM", "ANGLE"):
        assert bpy.ops.shading_models.recompute_normals(weighting=weighting) == {"FINISHED"}
        mesh = sphere.data
        assert mesh.has_custom_normals
        expected, _ = scenes.face_average_normals(sphere, weighting)
        to_world = sphere.matrix_world.to_3x3().inverted().transposed()
        for poly in mesh.polygons:
            for corner in poly.loop_indices:
                got = (to_world @ mesh.corner_normals[corner].vector).normalized()
                assert got.angle(expected[mesh.loops[corner].vertex_index], 0.0) < math.radians(1.0)


def test_recompute_normals_says_when_a_later_modifier_changes_the_normals_shown(capfd):
    """Shade Auto Smooth's Smooth by Angle modifier splits the custom normals at its sharp
    edges: what the viewport shows there is not what was recomputed (a stranger's pass:
    fandisk, 11 % of its corners), and the operator said only that it succeeded."""
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.object
    select_only(cube)
    capfd.readouterr()
    assert bpy.ops.shading_models.recompute_normals() == {"FINISHED"}
    assert "change the normals after" not in capfd.readouterr().out
    # Smooth by Angle as Shade Auto Smooth adds it: a node tree that sets edges sharp with
    # Set Shade Smooth (built here: the bpy module of 4.5 has no Essentials asset to add).
    tree = bpy.data.node_groups.new("Smooth by Angle", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    group_in, group_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    shade = tree.nodes.new("GeometryNodeSetShadeSmooth")
    tree.links.new(group_in.outputs[0], shade.inputs[0])
    tree.links.new(shade.outputs[0], group_out.inputs[0])
    cube.modifiers.new("Smooth by Angle", "NODES").node_group = tree
    smooth = ["Smooth by Angle"]
    assert bpy.ops.shading_models.recompute_normals() == {"FINISHED"}
    out = capfd.readouterr().out
    assert f"'Cube': the modifier '{smooth[0]}' changes the normals after these custom normals" in out
    cube.modifiers.new("Weighted", "WEIGHTED_NORMAL")
    assert bpy.ops.shading_models.recompute_normals() == {"FINISHED"}
    out = capfd.readouterr().out  # (in either order: Blender may keep Smooth by Angle last)
    assert "change the normals after" in out and f"'{smooth[0]}'" in out and "'Weighted'" in out


def test_undo_restores_the_mesh_after_a_bake_and_after_recompute_normals(undo):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
    bpy.ops.shading_models.bake(model="FLAT")
    undo.baseline()
    before = scenes.attribute_snapshot(sphere.data)

    assert undo.call(bpy.ops.shading_models.bake, model="GOURAUD", name="Flat") == {"FINISHED"}
    assert undo.call(bpy.ops.shading_models.recompute_normals, weighting="AREA") == {"FINISHED"}
    assert bpy.data.meshes["Sphere"].has_custom_normals
    undo.undo()
    assert not bpy.data.meshes["Sphere"].has_custom_normals
    assert bpy.data.meshes["Sphere"].color_attributes["Flat"].domain == "POINT"
    undo.undo()
    mesh = bpy.data.meshes["Sphere"]  # undo reloads the data: old references are gone
    assert scenes.attribute_snapshot(mesh) == before
    assert mesh.color_attributes["Flat"].domain == "CORNER"
    undo.redo()
    assert bpy.data.meshes["Sphere"].color_attributes["Flat"].domain == "POINT"


def test_mesh_normals_split_vertices_at_sharp_edges_and_custom_normals_join_them():
    cube = scenes.cube()  # flat-shaded: every corner carries its face's normal
    cube.data.materials.append(scenes.material("Matte", ka=0.05, kd=0.9, ks=0.0))
    scenes.sun((0.3, -0.5, 1.0))
    select_only(cube)
    assert bpy.ops.shading_models.bake(model="GOURAUD", normal_source="MESH", name="Sharp") == {"FINISHED"}
    assert cube.data.color_attributes["Sharp"].domain == "CORNER"
    got = colors(cube.data, "Sharp")[:, :3]
    for poly in cube.data.polygons:
        for corner in poly.loop_indices:
            v = cube.data.loops[corner].vertex_index
            expected = reference_color(bpy.context.scene, cube.data.materials[0], cube.data.vertices[v].co, poly.normal)
            np.testing.assert_allclose(got[corner], expected, atol=2e-6)
    bpy.ops.shading_models.recompute_normals()
    assert bpy.ops.shading_models.bake(model="GOURAUD", normal_source="MESH", name="Smooth") == {"FINISHED"}
    assert cube.data.color_attributes["Smooth"].domain == "POINT"


def test_preview_material_shows_the_bake_and_leaves_the_meshs_materials(tmp_path, addon_module):
    import importlib

    plane_mesh = bpy.data.meshes.new("Plane")
    plane_mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    plane = bpy.data.objects.new("Plane", plane_mesh)
    bpy.context.scene.collection.objects.link(plane)
    own = scenes.material("Own", ka=0.2, kd=0.6, ks=0.0, diffuse_color=(0.9, 0.5, 0.1))
    plane_mesh.materials.append(own)
    scenes.sun((0.2, 0.1, 1.0))
    scenes.camera((0, 0, 5), ortho=True)
    bpy.context.scene.camera.data.ortho_scale = 1.0  # the quad fills the view
    select_only(plane)
    bpy.ops.shading_models.bake(model="FLAT", preview_material=True)
    baked = colors(plane_mesh, "Flat")[0, :3]
    slot = plane.material_slots[0]
    assert slot.link == "OBJECT" and slot.material.name == "Shading Models Preview"
    assert list(plane_mesh.materials) == [own]
    bpy.ops.shading_models.bake(model="FLAT", name="Again", preview_material=True)
    np.testing.assert_array_equal(colors(plane_mesh, "Again")[0, :3], baked)  # read through the preview

    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(tmp_path / "preview.exr")
    bpy.ops.render.render(write_still=True)
    oiio = importlib.import_module(f"{addon_module.__name__}.addon.blender.oiio").open_image_io()
    pixels = oiio.ImageBuf(str(tmp_path / "preview.exr")).get_pixels(oiio.FLOAT)
    np.testing.assert_allclose(pixels[..., :3].reshape(-1, 3), np.tile(baked, (64, 1)), atol=1e-3)
