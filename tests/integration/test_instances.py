"""An object whose Geometry Nodes output is only instances says so, for every target."""

import bpy
import numpy as np
import pytest

import scenes
from scenes import select_only

MESSAGE = "'Scatter' outputs instances (Geometry Nodes): add a Realize Instances node to bake it"


def scatter(realize=False):
    """A UV-mapped plane whose Geometry Nodes put a small cube on each of its vertices."""
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    obj = bpy.context.object
    obj.name = "Scatter"
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    group_in, group_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    on_points, cube = tree.nodes.new("GeometryNodeInstanceOnPoints"), tree.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.4, 0.4, 0.4)
    tree.links.new(group_in.outputs[0], on_points.inputs["Points"])
    tree.links.new(cube.outputs["Mesh"], on_points.inputs["Instance"])
    output = on_points.outputs["Instances"]
    if realize:
        realized = tree.nodes.new("GeometryNodeRealizeInstances")
        tree.links.new(output, realized.inputs["Geometry"])
        output = realized.outputs["Geometry"]
    tree.links.new(output, group_out.inputs[0])
    obj.modifiers.new("Scatter", "NODES").node_group = tree
    scenes.sun()
    scenes.camera((0.0, -6.0, 4.0))
    select_only(obj)
    return obj


@pytest.mark.parametrize(
    "run",
    [
        lambda: bpy.ops.shading_models.bake(model="GOURAUD"),
        lambda: bpy.ops.shading_models.bake(model="PHONG", target="IMAGE", resolution=64),
        lambda: bpy.ops.shading_models.preview(resolution=64),
    ],
    ids=["vertex colours", "image", "preview"],
)
def test_instances_are_named_for_what_they_are(run):
    obj = scatter()
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert len(evaluated.data.polygons) == 0  # the shapes are instances, not mesh
    with pytest.raises(RuntimeError, match=MESSAGE.replace("(", r"\(").replace(")", r"\)")) as error:
        run()
    assert "UV map" not in str(error.value) and "topology" not in str(error.value)
    assert "Shading Models Preview" not in bpy.data.images and len(bpy.data.images) == 0
    assert not obj.data.color_attributes


def test_realized_instances_are_shaded(addon_module):
    scatter(realize=True)
    assert bpy.ops.shading_models.preview(models={"FLAT"}, resolution=64, samples="1") == {"FINISHED"}
    image = bpy.data.images["Shading Models Preview"]
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    assert (pixels.reshape(-1, 4)[:, 3] > 0).sum() > 50  # the four cubes show
