"""Cycles set up as the cross-checks bake with it, and their figures printed (a helper module
the tests share; named so as not to shadow Blender's own ``cycles`` add-on)."""

import bpy
import numpy as np

import scenes


def cycles_scene():
    sun = scenes.sun((0.3, -0.5, 0.8))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.render.bake.margin = 0


def report(what, difference):
    print(f"\n{what}: {difference.size} samples, median {np.median(difference):.1e}, "
          f"99th percentile {np.percentile(difference, 99):.1e}, max {difference.max():.1e}")


def cycles_image_bake(obj, size, pass_filter=frozenset({"DIRECT"}), uv_layer="UVMap", bake_type="DIFFUSE"):
    """Cycles' bake of ``obj`` (DIFFUSE with ``pass_filter``, or another ``bake_type``: AO) into
    a float image through ``uv_layer``, through an Image Texture node made active in each of
    its materials and removed after; (size², 4)."""
    target = bpy.data.images.new("Cycles", size, size, float_buffer=True)
    for material in obj.data.materials:
        node = material.node_tree.nodes.new("ShaderNodeTexImage")
        node.image = target
        material.node_tree.nodes.active = node
    extra = {"pass_filter": set(pass_filter)} if bake_type == "DIFFUSE" else {}
    assert bpy.ops.object.bake(type=bake_type, target="IMAGE_TEXTURES", uv_layer=uv_layer, **extra) == {"FINISHED"}
    pixels = np.empty(size * size * 4, np.float32)
    target.pixels.foreach_get(pixels)
    for material in obj.data.materials:
        material.node_tree.nodes.remove(material.node_tree.nodes.active)
    bpy.data.images.remove(target)
    return pixels.reshape(-1, 4)
