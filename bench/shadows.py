#!/usr/bin/env python3
"""The shadows and ambient occlusion benchmark (issue 23), beside Cycles' bake of the same.

    .venv/bin/python bench/shadows.py          (alone; ``make bench`` runs it too)

Scenes: the vertex bench's displaced grid of 100,489 vertices (200k triangles) under the
bench's sun, with a box hovering over it so that the shadow is not empty; and the image
bench's UV sphere (98,304 faces) at 1024² over a floor. Interleaved rounds (harness), medians:

- ours through ``bpy.ops.shading_models.bake``: without rays, with shadows (the sun; a point
  light instead), with ambient occlusion of 16 rays; at 1024² Phong without and with shadows;
- Cycles' DIFFUSE/DIRECT bake of the same (CPU, 1 sample: its shadow rays included);
- Blender's own ray caster on the same shadow rays, for the record of why the add-on casts its
  own (Geometry Nodes' Raycast node on a point cloud of the ray origins, in a scene of its
  own, evaluated through the depsgraph: the build of its BVH, then the rays).

Prints one table with the targets (PASS/MISS) and the ratios measured in this run, and writes
out/bench_shadows.json. The machine is shared: read the ratios, not the seconds alone.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # first: it points Blender at a throwaway user folder before bpy is imported

# isort: split
import bpy  # noqa: E402
import numpy as np  # noqa: E402
from harness import REPO_ROOT, Case, interleaved_runs, median_of, progress, run_operator  # noqa: E402
from memory import peak_memory_mib  # noqa: E402
from scene import add_grid_object, add_sphere_object, remove_object, select_only  # noqa: E402

SIDE = 317  # 100,489 vertices, as the vertex bench's 100k grid
SPHERE = (384, 256)  # the image bench's sphere
IMAGE_SIZE = 1024
RUNS = 5
CYCLES_RUNS = 3
TARGETS = {  # seconds, issue 23
    "shadows, one light, 100k vertices": ("grid: shadows (sun)", 0.15),
    f"shadows, one light, {IMAGE_SIZE}²": (f"sphere {IMAGE_SIZE}²: Phong, shadows", 1.0),
    "ambient occlusion, 16 rays, 100k vertices": ("grid: ambient occlusion (16 rays)", 2.0),
}
OUT_FILE = REPO_ROOT / "out" / "bench_shadows.json"


def box_over(z: float, size: float, name: str = "Blocker"):
    bpy.ops.mesh.primitive_cube_add(size=size, location=(0.0, 0.0, z))
    box = bpy.context.object
    box.name = name
    return box


def bake(**options):
    return lambda: run_operator(bpy.ops.shading_models.bake, **options)


def cycles_bake(target: str):
    return lambda: run_operator(bpy.ops.object.bake, type="DIFFUSE", pass_filter={"DIRECT"}, target=target)


def world_triangles(objects) -> tuple[np.ndarray, np.ndarray]:
    """World positions and loop triangles of ``objects`` joined, for Blender's ray caster."""
    points, corners, offset = [], [], 0
    for obj in objects:
        mesh = obj.data
        mesh.calc_loop_triangles()
        local = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.attributes["position"].data.foreach_get("vector", local)
        matrix = np.array(obj.matrix_world)
        points.append(local.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3])
        tris = np.empty(len(mesh.loop_triangles) * 3, np.uint32)
        mesh.loop_triangles.foreach_get("vertices", tris)
        corners.append(tris.reshape(-1, 3).astype(np.int64) + offset)
        offset += len(mesh.vertices)
    return np.concatenate(points), np.concatenate(corners)


class NodesRaycast:
    """Geometry Nodes' Raycast node from bpy (the lead's prototype, /work/proto-gn-raycast.py):
    the casters as one mesh, the rays as a point cloud with its directions and lengths, a
    Store Named Attribute of Is Hit, evaluated in a scene of its own. Bench only."""

    def __init__(self, points: np.ndarray, corners: np.ndarray):
        self.scene = bpy.data.scenes.new("Bench rays")
        mesh = bpy.data.meshes.new("Bench casters")
        mesh.vertices.add(len(points))
        mesh.attributes["position"].data.foreach_set("vector", points.astype(np.float32).ravel())
        mesh.loops.add(corners.size)
        mesh.attributes[".corner_vert"].data.foreach_set("value", corners.astype(np.int32).ravel())
        mesh.polygons.add(len(corners))
        mesh.polygons.foreach_set("loop_start", np.arange(0, corners.size, 3, dtype=np.uint32))
        mesh.update()
        self.casters = bpy.data.objects.new("Bench casters", mesh)
        self.scene.collection.objects.link(self.casters)
        self.group = self._group()

    def _group(self):
        group = bpy.data.node_groups.new("Bench rays", "GeometryNodeTree")
        group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        nodes, links = group.nodes, group.links
        given, out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
        info = nodes.new("GeometryNodeObjectInfo")
        info.transform_space = "ORIGINAL"
        info.inputs["Object"].default_value = self.casters
        ray = nodes.new("GeometryNodeRaycast")
        direction, length = nodes.new("GeometryNodeInputNamedAttribute"), nodes.new("GeometryNodeInputNamedAttribute")
        direction.data_type, length.data_type = "FLOAT_VECTOR", "FLOAT"
        direction.inputs["Name"].default_value, length.inputs["Name"].default_value = "ray_dir", "ray_len"
        store = nodes.new("GeometryNodeStoreNamedAttribute")
        store.data_type, store.domain = "BOOLEAN", "POINT"
        store.inputs["Name"].default_value = "hit"
        links.new(info.outputs["Geometry"], ray.inputs["Target Geometry"])
        links.new(direction.outputs["Attribute"], ray.inputs["Ray Direction"])
        links.new(length.outputs["Attribute"], ray.inputs["Ray Length"])
        links.new(given.outputs[0], store.inputs["Geometry"])
        links.new(ray.outputs["Is Hit"], store.inputs["Value"])
        links.new(store.outputs[0], out.inputs[0])
        return group

    def cast(self, origins: np.ndarray, directions: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        count = len(origins)
        mesh = bpy.data.meshes.new("Bench ray points")
        mesh.vertices.add(count)
        mesh.attributes["position"].data.foreach_set("vector", origins.astype(np.float32).ravel())
        mesh.attributes.new("ray_dir", "FLOAT_VECTOR", "POINT").data.foreach_set("vector", directions.astype(np.float32).ravel())
        mesh.attributes.new("ray_len", "FLOAT", "POINT").data.foreach_set("value", lengths.astype(np.float32))
        points = bpy.data.objects.new("Bench ray points", mesh)
        self.scene.collection.objects.link(points)
        points.modifiers.new("Rays", "NODES").node_group = self.group
        with bpy.context.temp_override(scene=self.scene, view_layer=self.scene.view_layers[0]):
            depsgraph = bpy.context.evaluated_depsgraph_get()
        hit = np.empty(count, bool)
        points.evaluated_get(depsgraph).data.attributes["hit"].data.foreach_get("value", hit)
        bpy.data.objects.remove(points)
        bpy.data.meshes.remove(mesh)
        return hit

    def remove(self) -> None:
        mesh = self.casters.data
        bpy.data.objects.remove(self.casters)
        bpy.data.meshes.remove(mesh)
        bpy.data.node_groups.remove(self.group)
        bpy.data.scenes.remove(self.scene)


def nodes_raycast_runs(objects, obj, direction: np.ndarray, runs: int) -> dict[str, list[float]]:
    """Blender's ray caster on the grid's shadow rays toward the sun (from each vertex facing it,
    lifted 1e-5 along its normal, as float32 needs): its first evaluation (the BVH built) and
    the rays alone (the BVH cached), against the add-on's caster on the same rays."""
    mesh = obj.data
    points, corners = world_triangles(objects)
    normals = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertex_normals.foreach_get("vector", normals)
    normals = normals.reshape(-1, 3)
    facing = normals @ direction > 0.0
    origins = points[: len(mesh.vertices)][facing] + 1e-5 * normals[facing]
    directions = np.tile(direction, (len(origins), 1))
    lengths = np.full(len(origins), 100.0)
    rays = harness.addon_module(ADDON, "addon.shading.rays")
    occluders = rays.Occluders(points, corners)
    times: dict[str, list[float]] = {"Blender's ray caster, BVH and rays": [], "Blender's ray caster, rays": [],
                                     "the add-on's caster": []}
    agreement = []
    for _ in range(runs):
        caster = NodesRaycast(points, corners)
        start = time.perf_counter()
        caster.cast(origins[:1], directions[:1], lengths[:1])
        built = time.perf_counter()
        theirs = caster.cast(origins, directions, lengths)
        cast = time.perf_counter()
        caster.remove()
        times["Blender's ray caster, BVH and rays"].append(cast - start)
        times["Blender's ray caster, rays"].append(cast - built)
        start = time.perf_counter()
        family = rays.Parallel(rays.Occluders(points, corners), direction)
        ours = family.blocked(points[: len(mesh.vertices)][facing], rays.offset(occluders, points))
        times["the add-on's caster"].append(time.perf_counter() - start)
        agreement.append(int(np.count_nonzero(ours != theirs)))
    times["rays"] = [float(len(origins))]
    times["disagreeing rays"] = [float(max(agreement))]
    return times


def memory_rows(obj) -> dict[str, list[float]]:
    """The peak above the baseline of a shadows bake and of an AO bake of the grid (MiB),
    beside the add-on's estimate of its ray caster (targets/memory.ray_cast_bytes) and of the
    colour bake itself (attribute_bake_bytes)."""
    memory = harness.addon_module(ADDON, "addon.targets.memory")
    surface = harness.addon_module(ADDON, "addon.surface")
    select_only(obj)
    occluders = surface.gather(bpy.context, [obj]).scene_casters().occluders
    mesh = [(len(obj.data.vertices), len(obj.data.loops))]
    rows = {}
    for label, options, lights, directions in (("shadows", {"shadows": True}, 1, 0),
                                               ("ambient occlusion", {"ambient_occlusion": True}, 0, 32)):
        peak, _ = peak_memory_mib(bake(model="GOURAUD", name="Memory", **options))
        estimate = memory.ray_cast_bytes(len(occluders), len(occluders.points), lights, directions)
        estimate += memory.attribute_bake_bytes(mesh)
        rows[f"peak MiB, {label}"] = [peak]
        rows[f"estimate MiB, {label}"] = [estimate / 2**20]
    return rows


def grid_cases() -> dict[str, Case]:
    common = {"model": "GOURAUD", "name": "Rays"}
    return {
        "grid: no rays": Case(bake(**common), RUNS),
        "grid: shadows (sun)": Case(bake(**common, shadows=True), RUNS),
        "grid: ambient occlusion (16 rays)": Case(bake(**common, ambient_occlusion=True, ao_samples=16,
                                                       ao_distance=0.5), 3),
        "grid: Cycles DIFFUSE/DIRECT": Case(cycles_bake("VERTEX_COLORS"), CYCLES_RUNS),
    }


def bench_grid(material) -> dict:
    obj = add_grid_object("Shadow grid", SIDE, material)
    box = box_over(0.6, 0.6)
    box.data.materials.append(material)
    sun = bpy.data.objects["Sun"]
    direction = np.array(sun.matrix_world)[:3, 2]
    select_only(obj)
    progress(f"shadows: grid of {len(obj.data.vertices):,} vertices; {RUNS} rounds")
    runs = interleaved_runs(grid_cases())
    # A point light instead of the sun: the rays converge.
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.location = (0.3, -0.2, 2.0)
    bpy.context.scene.collection.objects.link(lamp)
    sun.hide_render = True
    select_only(obj)
    runs.update(interleaved_runs({"grid: shadows (point light)": Case(bake(model="GOURAUD", name="Rays", shadows=True),
                                                                      RUNS)}))
    sun.hide_render = False
    bpy.data.objects.remove(lamp)
    runs.update(nodes_raycast_runs([obj, box], obj, direction, 3))
    runs.update(memory_rows(obj))
    remove_object(box)
    remove_object(obj)
    return runs


def bench_sphere(material) -> dict:
    obj = add_sphere_object("Shadow sphere", *SPHERE, material)
    bpy.ops.mesh.primitive_plane_add(size=6.0, location=(0.0, 0.0, -1.2))
    floor = bpy.context.object
    floor.data.materials.append(material)
    target = bpy.data.images.new("Cycles shadows", IMAGE_SIZE, IMAGE_SIZE, float_buffer=True)
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = target
    material.node_tree.nodes.active = node
    bpy.context.scene.render.bake.margin = 16
    select_only(obj)
    common = {"model": "PHONG", "target": "IMAGE", "name": "Shadows", "resolution": IMAGE_SIZE}
    progress(f"shadows: sphere at {IMAGE_SIZE}²")
    runs = interleaved_runs({
        f"sphere {IMAGE_SIZE}²: Phong": Case(bake(**common), 3),
        f"sphere {IMAGE_SIZE}²: Phong, shadows": Case(bake(**common, shadows=True), 3),
        f"sphere {IMAGE_SIZE}²: Cycles DIFFUSE/DIRECT": Case(cycles_bake("IMAGE_TEXTURES"), 2),
    })
    material.node_tree.nodes.remove(node)
    bpy.data.images.remove(target)
    remove_object(floor)
    remove_object(obj)
    return runs


def format_report(medians: dict[str, float], info: dict) -> str:
    lines = ["Shadows and ambient occlusion (issue 23), medians, seconds:", ""]
    width = max(len(name) for name in medians)
    for name, seconds in medians.items():
        if name in ("rays", "disagreeing rays") or name.startswith(("peak MiB", "estimate MiB")):
            lines.append(f"  {name:<{width}}  {seconds:8,.0f}")
        else:
            lines.append(f"  {name:<{width}}  {seconds:8.3f}")
    lines += ["", "Ratios in this run:"]
    pairs = [
        ("grid: shadows (sun)", "grid: no rays"), ("grid: shadows (point light)", "grid: no rays"),
        ("grid: ambient occlusion (16 rays)", "grid: no rays"), ("grid: Cycles DIFFUSE/DIRECT", "grid: shadows (sun)"),
        (f"sphere {IMAGE_SIZE}²: Phong, shadows", f"sphere {IMAGE_SIZE}²: Phong"),
        (f"sphere {IMAGE_SIZE}²: Cycles DIFFUSE/DIRECT", f"sphere {IMAGE_SIZE}²: Phong, shadows"),
        ("Blender's ray caster, BVH and rays", "the add-on's caster"), ("Blender's ray caster, rays", "the add-on's caster"),
    ]
    for a, b in pairs:
        if a in medians and b in medians:
            lines.append(f"  {a} / {b}: {medians[a] / medians[b]:.2f}")
    lines += ["", "Targets:"]
    for what, (case, limit) in TARGETS.items():
        got = medians.get(case)
        verdict = "PASS" if got is not None and got <= limit else "MISS"
        lines.append(f"  {verdict}  {what}: {got:.3f} s (target ≤ {limit} s)")
    if info.get("others_cpu_s") is not None:
        lines.append(f"\nOther processes took {info['others_cpu_s']:.0f} core-seconds during the {info['run_s']:.0f} s run.")
    return "\n".join(lines)


def run(addon, material) -> dict:
    """Both scenes, printed; the medians (by case) for the JSON."""
    global ADDON
    ADDON = addon
    started, cpu_before = time.perf_counter(), harness.cpu_seconds()
    runs = {**bench_grid(material), **bench_sphere(material)}
    medians = median_of(runs)
    info = harness.machine(harness.others_cpu_seconds(cpu_before), time.perf_counter() - started)
    print("\n" + format_report(medians, info))
    OUT_FILE.parent.mkdir(parents=True, exist_ok=True)
    OUT_FILE.write_text(json.dumps({"machine": info, "runs": runs, "medians": medians,
                                    "targets": {k: {"case": c, "limit_s": v, "median_s": medians.get(c)}
                                                for k, (c, v) in TARGETS.items()}}, indent=1))
    return medians


ADDON = None


def main() -> int:
    import scene

    addon = harness.install_extension(harness.find_zip())
    material = scene.setup_scene()
    run(addon, material)
    print(f"wrote {OUT_FILE.relative_to(REPO_ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
