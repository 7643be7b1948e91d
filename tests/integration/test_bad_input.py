"""Bad input: a clear error, and nothing written that was not asked for."""

import bpy
import numpy as np
import pytest

import scenes
import state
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
    with pytest.raises(RuntimeError, match="apply it or bake to an image"):
        bake()
    assert state.snapshot() == before


def test_a_name_taken_by_another_kind_of_attribute_is_refused():
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    select_only(sphere)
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
