#!/usr/bin/env python3
"""Benchmark: the add-on's bakes against Cycles' own vertex-colour and image bakes, and the I/O floor.

    make bench                     (builds the zip, then runs this with the venv's Python)
    .venv/bin/python bench/bench.py

One process, real bpy. The built extension (newest ``dist/shading_models-*.zip``, or
``SHADING_MODELS_ZIP``) is installed into a throwaway Blender user folder and enabled, as a
user would have it, and then driven through ``bpy.ops.shading_models.bake``.

For a displaced grid of quads of ~100k and ~1M vertices it times (median of N runs,
interleaved round by round, after one untimed warm-up round):

- ours, Gouraud and flat (the operator, as a user calls it);
- the I/O floor: the reads and the write that no bake can avoid, via ``foreach_get/set``;
- Cycles' ``bake(type='DIFFUSE', pass_filter={'DIRECT'}, target='VERTEX_COLORS')``, CPU,
  1 sample;

and then, to show where the time goes, the floor's parts one by one and the Gouraud bake
stage by stage, by calling the installed add-on's internals.

For a smooth UV sphere of 98,304 faces (from numpy, with its UV map) it times image bakes at
1024² and 4096²: ``bake(target='IMAGE')`` for each of the four models against Cycles'
``bake(type='DIFFUSE', pass_filter={'DIRECT'}, target='IMAGE_TEXTURES')``, ``bake_images``
stage by stage, and the peak memory above the baseline of a 4096² bake (Linux: VmHWM after
resetting it through /proc/self/clear_refs).

Prints the tables and the targets with PASS/MISS; writes everything to ``out/bench.json``.
Exits 0 when a target is missed (this is a report, not a test); non-zero only on errors.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import importlib
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import ModuleType

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
DIST_DIR = REPO_ROOT / "dist"
OUT_FILE = REPO_ROOT / "out" / "bench.json"
EXTENSION_ID = "shading_models"
REPO_ID = "user_default"
ADDON_MODULE = f"bl_ext.{REPO_ID}.{EXTENSION_ID}"

GRIDS = {"100k": 317, "1M": 1001}  # grid side: 317² = 100,489 and 1001² = 1,002,001 vertices
RUNS = 5
CYCLES_RUNS = 3  # Cycles takes ~4 s per run at 1M vertices
TARGET_SPEEDUP_100K = 30.0  # Gouraud at least this many times faster than Cycles at 100k
TARGET_GOURAUD_1M_S = 0.25


@dataclass(frozen=True)
class ImageRuns:
    """How often each bake runs at one image size (4096² bakes take seconds: fewer runs)."""

    ours: int
    cycles: int
    stages: int
    warmup: bool  # one untimed round first; at 4096² the 1024² rounds have warmed up already


SPHERE = (384, 256)  # segments, rings: 98,304 faces, as primitive_uv_sphere_add(384, 256)
IMAGE_MODELS = {"FLAT": "flat", "GOURAUD": "Gouraud", "PHONG": "Phong", "FAST_PHONG": "fast Phong"}
# Cycles takes ~0.7 s at 1024² and ~23 s at 4096²: one run there keeps `make bench` under 2 min.
IMAGE_SIZES = {
    1024: ImageRuns(ours=3, cycles=3, stages=3, warmup=True),
    4096: ImageRuns(ours=2, cycles=1, stages=2, warmup=False),
}
IMAGE_MARGIN = 16  # the operator's default; Cycles' scene.render.bake.margin is set to it too
MEMORY_SIZE = 4096
MEMORY_MODELS = ("PHONG", "FAST_PHONG")
TARGET_PHONG_SPEEDUP_1K = 5.0  # Phong at least this many times faster than Cycles' bake at 1024²
TARGET_FAST_SHADING = 0.7  # fast Phong's "shading" stage at most this fraction of Phong's
TARGET_MEMORY_GIB = 1.5  # a 4096² bake's peak above the baseline

# --- a throwaway user folder, before bpy is imported (tools/blender_env.py) ----------------
sys.path.insert(0, str(REPO_ROOT / "tools"))
import blender_env  # noqa: E402  (the one start-up of tests, bench, tools and bin/shading-models)

USER_DIR = blender_env.user_folder("shading-models-bench-user-")  # removed at exit
bpy = blender_env.import_bpy()


class BenchError(Exception):
    """Something went wrong that makes the numbers meaningless."""


# --- installing the extension ------------------------------------------------------------
def find_zip() -> Path:
    try:
        return blender_env.find_zip()
    except blender_env.SetupError as error:
        raise BenchError(str(error)) from None


def install_extension(zip_path: Path) -> ModuleType:
    """Install and enable the zip as a user would; returns the add-on's top-level module."""
    try:
        blender_env.check_user_folder(bpy, USER_DIR)
        with quiet():
            return blender_env.install(bpy, zip_path)
    except blender_env.SetupError as error:
        raise BenchError(str(error)) from None


# --- output capture ----------------------------------------------------------------------
@contextlib.contextmanager
def quiet() -> Iterator[Callable[[], str]]:
    """Send fd 1 to a temp file: operators report every run (C and Python prints alike).

    Yields a function returning what was captured, so a failure can still show it.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 1)
        try:
            yield lambda: _read_sink(sink)
        finally:
            sys.stdout.flush()  # Python's buffered prints belong to the captured part
            os.dup2(saved, 1)
            os.close(saved)


def _read_sink(sink) -> str:
    sys.stdout.flush()
    sink.seek(0)
    return sink.read().decode(errors="replace")


def run_operator(operator, **props) -> None:
    with quiet() as captured:
        result = operator(**props)
    if result != {"FINISHED"}:
        raise BenchError(f"{operator.idname_py()}({props}) returned {result}:\n{captured()}")


# --- the scene ---------------------------------------------------------------------------
def grid_arrays(side: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions (V·3 float32) and quad corners (4F int32) of a displaced side×side grid."""
    axis = np.linspace(-1.0, 1.0, side, dtype=np.float32)
    x, y = np.meshgrid(axis, axis, indexing="xy")
    z = 0.1 * np.sin(5.0 * x) * np.cos(5.0 * y)
    positions = np.stack([x, y, z], axis=-1).astype(np.float32).ravel()
    i = np.arange(side - 1)
    first = (i[None, :] + side * i[:, None]).ravel()  # lower-left vertex of every quad
    corners = np.stack([first, first + 1, first + 1 + side, first + side], axis=-1)
    return positions, corners.astype(np.int32).ravel()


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


# --- timing ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One thing to time: ``run`` timed ``runs`` times, ``before`` (if any) untimed before each."""

    run: Callable[[], object]
    runs: int
    before: Callable[[], object] | None = None


def interleaved_runs(cases: dict[str, Case], warmup: bool = True) -> dict[str, list[float]]:
    """Seconds of each case's runs, after one untimed warm-up round unless ``warmup`` is off.

    Rounds take every case in turn rather than all runs of one case in a row: this machine's
    speed drifts over seconds, and interleaving keeps that drift out of the comparisons.
    """
    first = 1 if warmup else 0  # round 0 warms caches, imports and Cycles' kernels
    times: dict[str, list[float]] = {name: [] for name in cases}
    for round_ in range(max(case.runs for case in cases.values()) + first):
        for name, case in cases.items():
            if round_ >= case.runs + first:
                continue
            if case.before is not None:
                case.before()
            start = time.perf_counter()
            case.run()
            if round_ >= first:
                times[name].append(time.perf_counter() - start)
    return times


def ours(model: str) -> Callable[[], None]:
    return lambda: run_operator(bpy.ops.shading_models.bake, model=model)


def io_floor_parts(mesh) -> dict[str, Callable[[], None]]:
    """The reads and the write a bake cannot avoid, one callable each.

    Buffers and the target attribute exist beforehand: this is the floor of the I/O itself.
    Attributes are looked up by name on every call, as a bake must (lookups are cheap).
    """
    v, c, f = len(mesh.vertices), len(mesh.loops), len(mesh.polygons)
    positions = np.empty(v * 3, np.float32)
    corner_verts = np.empty(c, np.int32)
    # loop_start is an unsigned RNA int: a uint32 buffer is copied raw (0.4 ms at 1M faces),
    # an int32 one goes item by item (30 ms), measured on bpy 4.5.17 and 5.0.1.
    face_starts = np.empty(f, np.uint32)
    colors = np.ones(v * 4, np.float32)
    if mesh.attributes.get("Floor") is None:
        mesh.attributes.new("Floor", "FLOAT_COLOR", "POINT")
    return {
        "read position": lambda: mesh.attributes["position"].data.foreach_get("vector", positions),
        "read .corner_vert": lambda: mesh.attributes[".corner_vert"].data.foreach_get("value", corner_verts),
        "read loop_start u32": lambda: mesh.polygons.foreach_get("loop_start", face_starts),
        "write color": lambda: mesh.attributes["Floor"].data.foreach_set("color", colors),
    }


def together(parts: dict[str, Callable[[], None]]) -> Callable[[], None]:
    def run() -> None:
        for part in parts.values():
            part()

    return run


def cycles_bake() -> None:
    run_operator(bpy.ops.object.bake, type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS")


def activate_cycles_target(mesh) -> Callable[[], None]:
    def run() -> None:
        mesh.color_attributes.active_color = mesh.color_attributes["Cycles"]

    return run


def check_results(mesh) -> dict[str, float]:
    """Each bake wrote something plausible: a bench that times a no-op is worse than none."""
    expected = {
        "Gouraud": ("POINT", len(mesh.vertices)),
        "Flat": ("CORNER", len(mesh.loops)),
        "Cycles": ("POINT", len(mesh.vertices)),
    }
    means = {}
    for name, (domain, count) in expected.items():
        attribute = mesh.color_attributes.get(name)
        if attribute is None or attribute.domain != domain or len(attribute.data) != count:
            raise BenchError(f"after the bakes, '{name}' is not a {domain} colour attribute of {count} values")
        values = np.empty(count * 4, np.float32)
        attribute.data.foreach_get("color", values)
        means[name] = float(values.reshape(-1, 4)[:, :3].mean())
        if not means[name] > 0.0:
            raise BenchError(f"'{name}' is black everywhere (mean {means[name]}): the bake did nothing")
    return means


# --- the stage breakdown -----------------------------------------------------------------
def stage_breakdown(addon: ModuleType, obj, runs: int) -> dict[str, list[float]]:
    """Seconds per stage of a Gouraud bake, ``runs`` times, as ``bake_object`` clocks them.

    Calls the installed add-on's own pipeline (not the repo's sources), so the stages are
    the operator's; "release arrays" is what is left of the call: freeing the temporaries.
    """
    bake = addon_module(addon, "addon.bake")
    options = bake.BakeOptions(model="GOURAUD")
    stages: dict[str, list[float]] = {}
    for i in range(runs + 1):
        seconds, _ = clocked_stages(addon, lambda depsgraph, lighting: [bake.bake_object(obj, depsgraph, lighting, options)])
        if i:  # run 0 is the warm-up, as for the operator
            append_stages(stages, seconds)
    return stages


def addon_module(addon: ModuleType, name: str) -> ModuleType:
    """A module of the installed add-on (``addon.bake``), not of the repo's sources."""
    return importlib.import_module(f"{addon.__name__}.{name}")


def clocked_stages(addon: ModuleType, bake: Callable[[object, object], list]) -> tuple[dict[str, float], list]:
    """Seconds per stage of one ``bake(depsgraph, lighting)`` (a list of results with ``.stages``).

    Reads the depsgraph and lights first, as the operator does; "release arrays" is what is
    left of the call after the pipeline's own stages: freeing its temporaries.
    """
    read = addon_module(addon, "addon.blender.lights")
    context = bpy.context
    start = time.perf_counter()
    depsgraph = context.evaluated_depsgraph_get()
    lighting = read.read_lighting(context.scene, context.view_layer, depsgraph)
    prepared = time.perf_counter()
    results = bake(depsgraph, lighting)
    elapsed = time.perf_counter() - prepared
    seconds = {"depsgraph and lights": prepared - start}
    for result in results:
        for name, value in result.stages.items():
            seconds[name] = seconds.get(name, 0.0) + value
    seconds["release arrays"] = elapsed - sum(r.seconds for r in results)
    return seconds, results


def append_stages(stages: dict[str, list[float]], seconds: dict[str, float]) -> None:
    for name, value in seconds.items():
        stages.setdefault(name, []).append(value)


# --- the benchmark -----------------------------------------------------------------------
def median_of(runs: dict[str, list[float]]) -> dict[str, float]:
    return {name: statistics.median(times) for name, times in runs.items()}


@dataclass
class MeshResult:
    mesh: str
    vertices: int
    corners: int
    faces: int
    build_s: float
    runs: dict[str, list[float]]
    floor_runs: dict[str, list[float]]  # the I/O floor by part
    stage_runs: dict[str, list[float]]  # the Gouraud bake by stage
    attribute_means: dict[str, float]
    medians: dict[str, float] = field(init=False)
    floor_medians: dict[str, float] = field(init=False)
    stage_medians: dict[str, float] = field(init=False)

    def __post_init__(self) -> None:
        self.medians = median_of(self.runs)
        self.floor_medians = median_of(self.floor_runs)
        self.stage_medians = median_of(self.stage_runs)

    @property
    def ratio(self) -> float:
        """How many times faster our Gouraud bake is than Cycles'."""
        return self.medians["cycles"] / self.medians["gouraud"]


def bench_mesh(label: str, side: int, material, addon: ModuleType) -> MeshResult:
    start = time.perf_counter()
    obj = add_grid_object(f"Grid {label}", side, material)
    build_s = time.perf_counter() - start
    mesh = obj.data
    progress(f"{label}: {len(mesh.vertices):,} vertices, built in {build_s:.2f} s; timing the bakes")
    floor = io_floor_parts(mesh)
    runs = interleaved_runs(
        {
            "gouraud": Case(ours("GOURAUD"), RUNS),
            "flat": Case(ours("FLAT"), RUNS),
            "io_floor": Case(together(floor), RUNS),
            "cycles": Case(cycles_bake, CYCLES_RUNS, before=activate_cycles_target(mesh)),
        }
    )
    progress(f"{label}: timing the I/O floor's parts and the Gouraud bake's stages")
    floor_runs = interleaved_runs({name: Case(part, RUNS) for name, part in floor.items()})
    stage_runs = stage_breakdown(addon, obj, RUNS)
    result = MeshResult(
        label,
        len(mesh.vertices),
        len(mesh.loops),
        len(mesh.polygons),
        build_s,
        runs,
        floor_runs,
        stage_runs,
        check_results(mesh),
    )
    remove_object(obj)
    return result


def progress(message: str) -> None:
    print(f"bench: {message}", file=sys.stderr, flush=True)


def cpu_seconds() -> tuple[float, float] | None:
    """Busy core-seconds of the whole machine (since boot) and of this process; None off Linux."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields
    own = os.times()
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK"), own.user + own.system


def others_cpu_seconds(before: tuple[float, float] | None) -> float | None:
    """Core-seconds other processes took since ``before``: what the machine was busy with, less us."""
    after = cpu_seconds()
    if before is None or after is None:
        return None
    return max((after[0] - before[0]) - (after[1] - before[1]), 0.0)


def machine(others_cpu_s: float | None, run_s: float) -> dict[str, object]:
    cpu = ""
    with contextlib.suppress(OSError):
        cpu = next(
            (
                line.split(":", 1)[1].strip()
                for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")
            ),
            "",
        )
    return {
        "nproc": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "cpu": cpu or platform.processor(),
        "platform": platform.platform(),
        "bpy": bpy.app.version_string,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "cycles_threads": bpy.context.scene.render.threads,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),  # reported, never changed
        # Other processes on these 2 cores skew every number (Cycles, on both cores, the most):
        # the core-seconds they took while this ran, against the run's wall-clock seconds.
        "others_cpu_s": others_cpu_s,
        "run_s": run_s,
    }


def targets(results: dict[str, MeshResult]) -> list[dict[str, object]]:
    small, large = results["100k"], results["1M"]
    return [
        {
            "target": f"Gouraud >= {TARGET_SPEEDUP_100K:g}x faster than Cycles at 100k vertices",
            "value": f"{small.ratio:.1f}x",
            "pass": small.ratio >= TARGET_SPEEDUP_100K,
        },
        {
            "target": f"1M-vertex Gouraud < {TARGET_GOURAUD_1M_S:g} s",
            "value": f"{large.medians['gouraud']:.3f} s",
            "pass": large.medians["gouraud"] < TARGET_GOURAUD_1M_S,
        },
    ]


# --- the image bakes ---------------------------------------------------------------------
def sphere_arrays(segments: int, rings: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions (V·3 float32), corner vertices and face starts (int32), corner UVs (C·2 float32)
    of a unit latitude/longitude sphere with the counts of ``primitive_uv_sphere_add``.

    Quads between the inner rings and a fan of triangles at each pole; u = longitude / 2π,
    v = 1 − colatitude / π, pole corners at mid-segment. UVs are per corner, so the seam
    (u = 0 | 1) needs no split vertices: the last column's faces simply use u = 1.
    """
    s, r = segments, rings
    theta = np.pi * np.arange(1, r) / r  # colatitude of the inner rings
    phi = 2.0 * np.pi * np.arange(s) / s
    ring = np.stack(
        [np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)), np.outer(np.cos(theta), np.ones(s))],
        axis=-1,
    )
    positions = np.concatenate([[(0.0, 0.0, 1.0)], ring.reshape(-1, 3), [(0.0, 0.0, -1.0)]]).astype(np.float32)
    north, south = 0, len(positions) - 1

    def vertex(k, j):  # inner ring k (1 … r−1), segment j (wrapping round)
        return 1 + (k - 1) * s + j % s

    def uv(k, j):  # ring k (0 … r), column j (0 … s: the seam's two sides are 0 and s)
        return np.stack(np.broadcast_arrays(j / s, 1.0 - k / r), axis=-1)

    j = np.arange(s)
    k, q = (a.ravel() for a in np.meshgrid(np.arange(1, r - 1), j, indexing="ij"))
    # Each face down its meridian, then east: counter-clockwise from outside and in UV space.
    faces = [
        ([np.full(s, north), vertex(1, j), vertex(1, j + 1)], [uv(0, j + 0.5), uv(1, j), uv(1, j + 1)]),
        (
            [vertex(k, q), vertex(k + 1, q), vertex(k + 1, q + 1), vertex(k, q + 1)],
            [uv(k, q), uv(k + 1, q), uv(k + 1, q + 1), uv(k, q + 1)],
        ),
        ([vertex(r - 1, j), np.full(s, south), vertex(r - 1, j + 1)], [uv(r - 1, j), uv(r, j + 0.5), uv(r - 1, j + 1)]),
    ]
    corners = np.concatenate([np.stack(v, axis=-1).ravel() for v, _ in faces]).astype(np.int32)
    uvs = np.concatenate([np.stack(t, axis=1).ravel() for _, t in faces]).astype(np.float32)
    sizes = np.concatenate([np.full(len(v[0]), len(v)) for v, _ in faces])
    return positions.ravel(), corners, (np.cumsum(sizes) - sizes).astype(np.int32), uvs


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


def cycles_image_node(material):
    """An Image Texture node, active in ``material``: Cycles bakes IMAGE_TEXTURES into it."""
    nodes = material.node_tree.nodes
    node = nodes.new("ShaderNodeTexImage")
    nodes.active = node
    return node


def cycles_image(size: int):
    return bpy.data.images.new(f"Cycles {size}", size, size, alpha=True, float_buffer=True)


def size_images(names: list[str], size: int) -> None:
    """Our images at ``size``² before the timed runs, as Cycles' image is: every timed run of
    either then bakes into an image of the right size, and no run pays for a resize."""
    for name in names:
        image = bpy.data.images.get(name)
        if image is None:
            image = bpy.data.images.new(name, size, size, alpha=True, float_buffer=True)
        elif tuple(image.size) != (size, size):
            image.generated_width, image.generated_height = size, size
        # A resize only drops the pixel buffer; reading the length generates it now.
        len(image.pixels)


def ours_image(model: str, size: int) -> Callable[[], None]:
    return lambda: run_operator(
        bpy.ops.shading_models.bake, target="IMAGE", model=model, resolution=size, margin=IMAGE_MARGIN
    )


def cycles_image_bake() -> None:
    run_operator(bpy.ops.object.bake, type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES")


def image_stage_breakdown(addon: ModuleType, obj, size: int, runs: ImageRuns) -> tuple[dict, dict[str, int]]:
    """Seconds per stage of ``bake_images`` for every model (model → stage → runs), interleaved
    round by round as the operator's runs are; and the texels covered and grown by the margin."""
    bake = addon_module(addon, "addon.bake")
    bake_image = addon_module(addon, "addon.bake_image")
    stages: dict[str, dict[str, list[float]]] = {model.lower(): {} for model in IMAGE_MODELS}
    texels: dict[str, int] = {}
    for round_ in range(runs.stages + runs.warmup):
        for model in IMAGE_MODELS:
            options = bake.BakeOptions(model=model, target="IMAGE", resolution=size, margin=IMAGE_MARGIN)
            seconds, results = clocked_stages(addon, functools.partial(bake_image.bake_images, [obj], options=options))
            if round_ >= runs.warmup:
                append_stages(stages[model.lower()], seconds)
            texels = {"covered": results[0].covered, "margin": results[0].margin}
    return stages, texels


def check_images(names: dict[str, str], size: int) -> dict[str, float]:
    """Every bake filled a size² image with something plausible (mean RGB > 0), by image name."""
    means = {}
    for name in [*names.values(), f"Cycles {size}"]:
        image = bpy.data.images.get(name)
        if image is None or tuple(image.size) != (size, size):
            raise BenchError(f"after the {size}² bakes, there is no {size}×{size} image '{name}'")
        pixels = np.empty(size * size * 4, np.float32)
        image.pixels.foreach_get(pixels)
        means[name] = float(pixels.reshape(-1, 4)[:, :3].mean())
        if not means[name] > 0.0:
            raise BenchError(f"the image '{name}' is black everywhere (mean {means[name]}): the bake did nothing")
    return means


# --- peak memory -------------------------------------------------------------------------
def proc_status_kib(key: str) -> int | None:
    """A field of /proc/self/status in KiB (VmRSS: resident now; VmHWM: its peak); None off Linux."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            name, _, value = line.partition(":")
            if name == key:
                return int(value.split()[0])
    return None


def max_rss_kib() -> int:
    import resource  # Unix only: imported where it is needed

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak  # bytes on macOS, KiB on Linux


def peak_memory_mib(run: Callable[[], object]) -> tuple[float, str]:
    """By how much ``run`` raised the resident memory at its peak (MiB), and how that was measured.

    Writing 5 to /proc/self/clear_refs resets VmHWM, the peak, to the current RSS (Linux), so
    VmHWM afterwards is the run's own peak. Without it ru_maxrss is the process's peak so far,
    which an earlier step may have set: an upper bound then.
    """
    gc.collect()
    baseline = proc_status_kib("VmRSS")
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        if baseline is None:
            baseline = max_rss_kib()
        run()
        return (max_rss_kib() - baseline) / 1024, "ru_maxrss after - RSS before (clear_refs not writable): an upper bound"
    run()
    return (proc_status_kib("VmHWM") - baseline) / 1024, "VmHWM after clear_refs=5 - VmRSS before"


def image_memory(names: dict[str, str], size: int) -> tuple[dict[str, float], str]:
    """Peak memory above baseline of one operator bake per MEMORY_MODELS, each into a new image.

    The model's image is removed first: a bake's cost includes the image it creates (a
    4096² float image is 256 MiB), not only its temporaries.
    """
    peaks, method = {}, ""
    for model in MEMORY_MODELS:
        image = bpy.data.images.get(names[model])
        if image is not None:
            bpy.data.images.remove(image)
        peaks[model.lower()], method = peak_memory_mib(ours_image(model, size))
    return peaks, method


# --- the image benchmark -----------------------------------------------------------------
@dataclass
class ImageSizeResult:
    size: int
    runs: dict[str, list[float]]  # the operator per model ("phong", …) and "cycles"
    stage_runs: dict[str, dict[str, list[float]]]  # model → bake_images stage → runs
    texels: dict[str, int]  # covered by the UV triangles, and grown by the margin
    image_means: dict[str, float]  # mean RGB of each image after the bakes
    medians: dict[str, float] = field(init=False)
    stage_medians: dict[str, dict[str, float]] = field(init=False)

    def __post_init__(self) -> None:
        self.medians = median_of(self.runs)
        self.stage_medians = {model: median_of(stages) for model, stages in self.stage_runs.items()}

    @property
    def ratios(self) -> dict[str, float]:
        """How many times faster each model's bake is than Cycles'."""
        return {model.lower(): self.medians["cycles"] / self.medians[model.lower()] for model in IMAGE_MODELS}


@dataclass
class ImageBench:
    mesh: dict[str, object]  # counts and build time of the sphere
    sizes: list[ImageSizeResult]
    memory_mib: dict[str, float]  # 4096² operator bake per model, above the baseline
    memory_method: str

    def at(self, size: int) -> ImageSizeResult:
        return next(r for r in self.sizes if r.size == size)


def bench_image_size(addon: ModuleType, obj, node, names: dict[str, str], size: int, runs: ImageRuns) -> ImageSizeResult:
    node.image = cycles_image(size)  # set up outside the timing, as our images are by size_images
    size_images(list(names.values()), size)
    progress(f"image {size}²: timing the operator per model and Cycles")
    cases = {model.lower(): Case(ours_image(model, size), runs.ours) for model in IMAGE_MODELS}
    cases["cycles"] = Case(cycles_image_bake, runs.cycles)
    times = interleaved_runs(cases, runs.warmup)
    progress(f"image {size}²: timing bake_images' stages per model")
    stage_runs, texels = image_stage_breakdown(addon, obj, size, runs)
    return ImageSizeResult(size, times, stage_runs, texels, check_images(names, size))


def bench_images(addon: ModuleType) -> ImageBench:
    start = time.perf_counter()
    obj = add_sphere_object("Sphere", *SPHERE, new_material("Bench image"))
    build_s = time.perf_counter() - start
    mesh = obj.data
    mesh.calc_loop_triangles()
    info = {
        "segments": SPHERE[0],
        "rings": SPHERE[1],
        "vertices": len(mesh.vertices),
        "faces": len(mesh.polygons),
        "corners": len(mesh.loops),
        "triangles": len(mesh.loop_triangles),
        "build_s": build_s,
        "built": "numpy arrays through foreach_set, UVs as the FLOAT2 corner attribute 'UVMap'; shade smooth",
    }
    progress(f"image: UV sphere of {info['faces']:,} faces built in {build_s:.2f} s")
    node = cycles_image_node(mesh.materials[0])
    scene = bpy.context.scene
    scene.render.bake.margin = IMAGE_MARGIN
    names = {model: addon_module(addon, "addon.bake").DEFAULT_NAMES[model] for model in IMAGE_MODELS}
    sizes = [bench_image_size(addon, obj, node, names, size, runs) for size, runs in IMAGE_SIZES.items()]
    progress(f"image: peak memory of {MEMORY_SIZE}² bakes")
    memory, method = image_memory(names, MEMORY_SIZE)
    remove_object(obj)
    return ImageBench(info, sizes, memory, method)


def image_targets(bench: ImageBench) -> list[dict[str, object]]:
    small = bench.at(1024)
    speedup = small.ratios["phong"]
    shading = small.stage_medians["fast_phong"]["shading"] / small.stage_medians["phong"]["shading"]
    worst = max(bench.memory_mib, key=bench.memory_mib.get)
    return [
        {
            "target": f"Phong >= {TARGET_PHONG_SPEEDUP_1K:g}x faster than Cycles' image bake at 1024²",
            "value": f"{speedup:.1f}x",
            "pass": speedup >= TARGET_PHONG_SPEEDUP_1K,
        },
        {
            "target": f"fast Phong's shading stage <= {TARGET_FAST_SHADING:g} of Phong's at 1024²",
            "value": f"{shading:.2f}",
            "pass": shading <= TARGET_FAST_SHADING,
        },
        {
            "target": f"a {MEMORY_SIZE}² bake < {TARGET_MEMORY_GIB:g} GiB above the baseline memory "
            f"(the larger of {' and '.join(IMAGE_MODELS[m] for m in MEMORY_MODELS)})",
            "value": f"{bench.memory_mib[worst]:.0f} MiB ({worst})",
            "pass": bench.memory_mib[worst] < TARGET_MEMORY_GIB * 1024,
        },
    ]


# --- report ------------------------------------------------------------------------------
def format_report(info: dict, results: dict[str, MeshResult], goals: list[dict]) -> str:
    lines = [
        f"Shading Models benchmark: bpy {info['bpy']}, {info['nproc']} cores ({info['cpu']}), "
        f"python {info['python']}, numpy {info['numpy']}"
        + (
            f"; other processes took {info['others_cpu_s']:.0f} core-s of the run's {info['run_s']:.0f} s"
            if info["others_cpu_s"] is not None
            else ""
        ),
        f"median of {RUNS} runs ({CYCLES_RUNS} for Cycles), interleaved, after a warm-up round; seconds;",
        "Cycles/ours = Cycles s / Gouraud s",
        "",
        f"{'mesh':<6}{'vertices':>11}{'Gouraud s':>11}{'flat s':>9}{'I/O floor s':>13}{'Cycles s':>10}"
        f"{'Cycles/ours':>13}",
    ]
    for r in results.values():
        m = r.medians
        lines.append(
            f"{r.mesh:<6}{r.vertices:>11,}{m['gouraud']:>11.4f}{m['flat']:>9.4f}{m['io_floor']:>13.4f}"
            f"{m['cycles']:>10.3f}{r.ratio:>12.1f}x"
        )
    lines += ["", "targets:"]
    lines += [f"  {'PASS' if g['pass'] else 'MISS'}  {g['target']}: {g['value']}" for g in goals]
    lines += ["", *format_parts("I/O floor by part", [(r.mesh, r.floor_medians) for r in results.values()])]
    lines += ["", *format_stages(list(results.values()))]
    return "\n".join(lines)


def format_parts(title: str, columns: list[tuple[str, dict[str, float]]], runs: int = RUNS) -> list[str]:
    """Named parts down, one (milliseconds, share of the column's sum) pair per column across."""
    wide = [(label, parts, part_width(label)) for label, parts in columns]
    lines = [
        f"{title}, median of {runs}:",
        f"  {'part':<22}" + "".join(f"{label + ' ms':>{w}}{'share':>7}" for label, _, w in wide),
    ]
    for name in columns[0][1]:
        lines.append(
            f"  {name:<22}" + "".join(f"{1e3 * p[name]:>{w}.2f}{p[name] / sum(p.values()):>7.0%}" for _, p, w in wide)
        )
    lines.append(f"  {'sum':<22}" + "".join(f"{1e3 * sum(p.values()):>{w}.2f}{'':>7}" for _, p, w in wide))
    return lines


def part_width(label: str) -> int:
    """Each column of milliseconds as wide as its label ("fast Phong ms"), at least 10."""
    return max(10, len(label) + 4)


def format_stages(results: list[MeshResult]) -> list[str]:
    """The Gouraud bake's stages per mesh, and the operator's own time to compare."""
    lines = format_parts("Gouraud bake by stage (the add-on's internals)", [(r.mesh, r.stage_medians) for r in results])
    lines.append(f"  {'operator':<22}" + "".join(f"{1e3 * r.medians['gouraud']:>10.2f}{'':>7}" for r in results))
    lines.append("  (operator - sum: the operator's own overhead, or noise: they are separate runs)")
    return lines


def format_image_report(bench: ImageBench, goals: list[dict]) -> str:
    m = bench.mesh
    widths = {model: max(10, len(label) + 4) for model, label in IMAGE_MODELS.items()}
    lines = [
        f"Image bakes: UV sphere of {m['segments']} segments × {m['rings']} rings ({m['faces']:,} faces, "
        f"{m['triangles']:,} triangles, {m['vertices']:,} vertices), built from numpy in {m['build_s']:.2f} s",
        f"bake(target='IMAGE') against Cycles' 1-sample DIFFUSE/DIRECT IMAGE_TEXTURES bake, float images, "
        f"margin {IMAGE_MARGIN}; seconds;",
        "medians, interleaved: "
        + "; ".join(
            f"{size}² of {runs.ours} ({runs.cycles} for Cycles){' after a warm-up round' if runs.warmup else ''}"
            for size, runs in IMAGE_SIZES.items()
        ),
        "",
        f"{'image':<14}" + "".join(f"{IMAGE_MODELS[model] + ' s':>{w}}" for model, w in widths.items()) + f"{'Cycles s':>10}",
    ]
    for r in bench.sizes:
        lines.append(
            f"{f'{r.size}²':<14}"
            + "".join(f"{r.medians[model.lower()]:>{w}.3f}" for model, w in widths.items())
            + f"{r.medians['cycles']:>10.3f}"
        )
        lines.append(f"{'  Cycles/ours':<14}" + "".join(f"{r.ratios[model.lower()]:>{w - 1}.1f}x" for model, w in widths.items()))
    lines += ["", "image targets:"]
    lines += [f"  {'PASS' if g['pass'] else 'MISS'}  {g['target']}: {g['value']}" for g in goals]
    for r, runs in zip(bench.sizes, IMAGE_SIZES.values(), strict=True):
        columns = [(IMAGE_MODELS[model], r.stage_medians[model.lower()]) for model in IMAGE_MODELS]
        lines += ["", *format_parts(f"{r.size}² image bake by stage (bake_images, the add-on's internals)", columns, runs.stages)]
        lines.append(
            f"  {'operator':<22}"
            + "".join(f"{1e3 * r.medians[model.lower()]:>{part_width(label)}.2f}{'':>7}" for model, label in IMAGE_MODELS.items())
        )
        lines.append(
            f"  ({r.texels['covered']:,} texels covered, {r.texels['margin']:,} grown by the margin; "
            f"Cycles {1e3 * r.medians['cycles']:.0f} ms)"
        )
    lines += ["", f"peak memory above the baseline, one {MEMORY_SIZE}² operator bake into a new image ({bench.memory_method}):"]
    lines += [f"  {IMAGE_MODELS[model]:<12}{bench.memory_mib[model.lower()]:>8.0f} MiB" for model in MEMORY_MODELS]
    return "\n".join(lines)


def write_json(
    info: dict, results: dict[str, MeshResult], images: ImageBench, goals: list[dict], zip_path: Path
) -> None:
    OUT_FILE.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "machine": info,
        "extension_zip": str(zip_path),
        "config": {
            "runs": RUNS,
            "cycles_runs": CYCLES_RUNS,
            "warmup_runs": 1,
            "interleaved": True,
            "grid_sides": GRIDS,
            "displacement": "z = 0.1 sin(5x) cos(5y) on [-1, 1]^2",
            "cycles": {
                "device": "CPU",
                "samples": 1,
                "type": "DIFFUSE",
                "pass_filter": ["DIRECT"],
                "target": "VERTEX_COLORS",
            },
        },
        "meshes": [{**asdict(r), "cycles_over_gouraud": r.ratio} for r in results.values()],
        "image": image_json(images),
        "targets": goals,  # the vertex-colour targets, then the image ones
    }
    OUT_FILE.write_text(json.dumps(data, indent=2) + "\n")


def image_json(images: ImageBench) -> dict[str, object]:
    return {
        "config": {
            "models": list(IMAGE_MODELS),
            "sizes": {size: asdict(runs) for size, runs in IMAGE_SIZES.items()},
            "interleaved": True,
            "margin": IMAGE_MARGIN,
            "float_image": True,
            "ours": "bpy.ops.shading_models.bake(target='IMAGE', model=..., resolution=...); stages from bake_images",
            "cycles": {
                "device": "CPU",
                "samples": 1,
                "type": "DIFFUSE",
                "pass_filter": ["DIRECT"],
                "target": "IMAGE_TEXTURES",
                "image": "float, alpha, size², in an active Image Texture node; created outside the timing",
            },
            "memory": {"size": MEMORY_SIZE, "models": list(MEMORY_MODELS), "method": images.memory_method},
        },
        "mesh": images.mesh,
        "sizes": [{**asdict(r), "cycles_over_ours": r.ratios} for r in images.sizes],
        "memory_mib": images.memory_mib,
    }


def main() -> int:
    started, cpu_before = time.perf_counter(), cpu_seconds()
    zip_path = find_zip()
    addon = install_extension(zip_path)
    material = setup_scene()
    if ADDON_MODULE not in bpy.context.preferences.addons:  # read_homefile keeps it; make sure
        raise BenchError(f"{ADDON_MODULE} was disabled by the scene reset")
    results = {label: bench_mesh(label, side, material, addon) for label, side in GRIDS.items()}
    images = bench_images(addon)
    info = machine(others_cpu_seconds(cpu_before), time.perf_counter() - started)
    goals, image_goals = targets(results), image_targets(images)
    print(format_report(info, results, goals))
    print("\n" + format_image_report(images, image_goals))
    write_json(info, results, images, goals + image_goals, zip_path)
    print(f"\nwrote {OUT_FILE.relative_to(REPO_ROOT)}; total {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except BenchError as error:
        print(f"bench: error: {error}", file=sys.stderr)
        code = 1
    except Exception:
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.exit(code)
