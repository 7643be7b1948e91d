"""Cross-check against Cycles: its DIFFUSE/DIRECT bake under a sun of strength 1 is cosθ/π.

With ka = ks = 0, kd = 1 and white, the add-on's bakes must be π × Cycles' — at vertices
(colour attributes) and at texel centres (images), on smooth- and flat-shaded meshes, so
that both interpolated (PHONG) and face (FLAT) normals are compared with what Cycles does
with the same normals. The figures are printed in the test report.
"""

import math

import bpy
import numpy as np
import pytest

import scenes
from scenes import select_only


def cycles_scene():
    sun = scenes.sun((0.3, -0.5, 0.8))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.render.bake.margin = 0


def colours(mesh, name):
    attribute = mesh.color_attributes[name]
    buffer = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", buffer)
    return buffer.reshape(-1, 4)[:, 0]


def report(what, difference):
    print(f"\n{what}: {difference.size} samples, median {np.median(difference):.1e}, "
          f"99th percentile {np.percentile(difference, 99):.1e}, max {difference.max():.1e}")


def test_vertex_colours_equal_pi_times_cycles_on_a_smooth_sphere():
    sphere = scenes.uv_sphere(segments=40, rings=20)
    scenes.cycles_white(sphere)
    cycles_scene()
    select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD", normal_source="MESH") == {"FINISHED"}
    sphere.data.color_attributes.new("Cycles", "FLOAT_COLOR", "POINT")
    sphere.data.color_attributes.active_color = sphere.data.color_attributes["Cycles"]
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS") == {"FINISHED"}
    difference = np.abs(colours(sphere.data, "Gouraud") - math.pi * colours(sphere.data, "Cycles"))
    report("GOURAUD vertex colours vs pi x Cycles", difference)
    assert np.percentile(difference, 99) < 1e-4


@pytest.mark.parametrize("model", ["FLAT", "PHONG"])
def test_a_flat_shaded_mesh_bakes_its_face_normals_as_cycles_does(model):
    sphere = scenes.uv_sphere(segments=24, rings=12, smooth=False)
    scenes.cycles_white(sphere)
    cycles_scene()
    select_only(sphere)
    size = 128
    # FLAT lights each face once with its normal; PHONG with the mesh's (flat) normals.
    normals = "MESH" if model == "PHONG" else "FACE_AVERAGE"
    assert bpy.ops.shading_models.bake(model=model, target="IMAGE", normal_source=normals, resolution=size, margin=0) == {"FINISHED"}
    ours = np.empty(size * size * 4, np.float32)
    bpy.data.images[f"{model.title()}_Sphere"].pixels.foreach_get(ours)
    target = bpy.data.images.new("Cycles", size, size, float_buffer=True)
    material = sphere.data.materials[0]
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = target
    material.node_tree.nodes.active = node
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES") == {"FINISHED"}
    theirs = np.empty(size * size * 4, np.float32)
    target.pixels.foreach_get(theirs)
    ours, theirs = ours.reshape(-1, 4), theirs.reshape(-1, 4)
    both = (ours[:, 3] == 1) & (theirs[:, 3] == 1)
    difference = np.abs(ours[both, 0] - math.pi * theirs[both, 0])
    report(f"{model} image of a flat-shaded sphere vs pi x Cycles", difference)
    assert both.mean() > 0.9 and np.median(difference) < 1e-4 and np.percentile(difference, 99) < 1e-3
