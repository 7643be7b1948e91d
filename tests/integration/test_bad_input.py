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
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj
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
