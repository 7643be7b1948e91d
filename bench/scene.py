"""The benchmark's scenes: displaced quad grids and a UV sphere built from numpy, the
material, the sun, camera and Cycles settings.
"""

from __future__ import annotations

import bpy
import numpy as np
from sphere import grid_arrays, sphere_arrays


def grid_mesh(name: str, side: int):
    """A mesh from numpy through foreach_set: primitive_uv_sphere_add is quadratic at 1M."""
    positions, corners = grid_arrays(side)
    return mesh_from_arrays(name, positions, corners, np.arange(0, len(corners), 4, dtype=np.int32))


def mesh_from_arrays(name: str, positions: np.ndarray, corners: np.ndarray, face_starts: np.ndarray):
    """A mesh of V·3 float32 positions, int32 corner vertices and int32 first corner of each face."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(positions) // 3)
    mesh.loops.add(len(corners))
    mesh.polygons.add(len(face_starts))
    mesh.attributes["position"].data.foreach_set("vector", positions)
    mesh.loops.foreach_set("vertex_index", corners)
    # Face sizes follow from the offsets (loop_total is read-only since Blender 4.0).
    mesh.polygons.foreach_set("loop_start", face_starts)
    mesh.update(calc_edges=True)
    return mesh


def new_material(name: str = "Bench"):
    """One material with the add-on's default coefficients, and nodes for Cycles to bake."""
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # Blender 4.x; on 5.0 use_nodes is deprecated and always on
        material.use_nodes = True
    return material


def setup_scene():
    """Empty scene, sun, camera and Cycles (CPU, 1 sample); returns the material."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    light = bpy.data.lights.new("Sun", "SUN")
    light.energy = 1.0  # Cycles' DIFFUSE/DIRECT is then cos θ / π, comparable in scale
    sun = bpy.data.objects.new("Sun", light)
    sun.rotation_euler = (0.5, 0.3, 0.0)
    scene.collection.objects.link(sun)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location = (0.0, -4.0, 3.0)
    camera.rotation_euler = (0.93, 0.0, 0.0)
    scene.collection.objects.link(camera)
    scene.camera = camera  # the default material has ks > 0, which needs a viewer
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    return new_material()


def add_grid_object(name: str, side: int, material):
    mesh = grid_mesh(name, side)
    mesh.materials.append(material)
    # Cycles writes its bake into the active colour attribute; ours sets its own active.
    mesh.color_attributes.new("Cycles", "FLOAT_COLOR", "POINT")
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    select_only(obj)
    return obj


def select_only(obj) -> None:
    bpy.context.view_layer.update()  # objects linked through bpy.data join the view layer on a sync
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def remove_object(obj) -> None:
    # One grid in the scene at a time: Cycles builds its BVH over every visible object.
    mesh = obj.data
    bpy.data.objects.remove(obj)
    bpy.data.meshes.remove(mesh)


def add_sphere_object(name: str, segments: int, rings: int, material):
    """The sphere, smooth, with its UV map: primitive_uv_sphere_add(384, 256) takes ~8 s."""
    positions, corners, face_starts, uvs = sphere_arrays(segments, rings)
    mesh = mesh_from_arrays(name, positions, corners, face_starts)
    # A UV map is a FLOAT2 corner attribute; uv_layers.new makes the first one active for render.
    mesh.uv_layers.new(name="UVMap")
    mesh.attributes["UVMap"].data.foreach_set("vector", uvs)
    mesh.shade_smooth()  # Cycles then interpolates normals, as our Gouraud and Phong do
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    select_only(obj)
    return obj
