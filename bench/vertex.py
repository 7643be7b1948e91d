"""The vertex-colour benchmark: our Gouraud and flat bakes against Cycles' and the I/O
floor on grids of ~100k and ~1M vertices, then the floor by part and the Gouraud bake by stage.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType

import bpy
import numpy as np
from harness import (
    BenchError,
    Case,
    addon_module,
    interleaved_runs,
    make_cold,
    median_of,
    progress,
    run_operator,
    stage_runs,
)
from scene import add_grid_object, remove_object

GRIDS = {"100k": 317, "1M": 1001}  # grid side: 317² = 100,489 and 1001² = 1,002,001 vertices
RUNS = 5
CYCLES_RUNS = 3  # Cycles takes ~4 s per run at 1M vertices


def ours(model: str, **options) -> Callable[[], None]:
    return lambda: run_operator(bpy.ops.shading_models.bake, model=model, **options)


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


def check_results(mesh, names: dict[str, str]) -> dict[str, float]:
    """Each bake wrote something plausible: a bench that times a no-op is worse than none."""
    expected = {
        names["GOURAUD"]: ("POINT", len(mesh.vertices)),
        names["FLAT"]: ("CORNER", len(mesh.loops)),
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


def stage_breakdown(addon: ModuleType, obj, runs: int, cold: Callable[[], None]) -> dict[str, list[float]]:
    """Seconds per stage of a cold Gouraud bake, ``runs`` times after a warm-up, as the installed
    add-on's colour-attribute target clocks them (``targets.run``: the operator's own path),
    with the bench's own GATHER before the call and REST after (see ``harness.clocked_stages``)."""
    attribute, targets = addon_module(addon, "addon.targets.attribute"), addon_module(addon, "addon.targets")
    options = attribute.AttributeOptions(model="GOURAUD")

    bake = {"gouraud": lambda inputs: targets.run(attribute.TARGET, inputs, options).results}
    stages, _ = stage_runs(addon, [obj], bake, runs, before=cold)
    return stages["gouraud"]


def output_names(addon: ModuleType) -> dict[str, str]:
    """The attribute each model's bake writes (its label, by the add-on's own rule)."""
    attribute = addon_module(addon, "addon.targets.attribute")
    return {model: attribute.AttributeOptions(model=model).output_name for model in ("GOURAUD", "FLAT")}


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
    cold = make_cold(addon, mesh)
    runs = interleaved_runs(
        {
            "gouraud": Case(ours("GOURAUD"), RUNS, before=cold),
            "gouraud warm": Case(ours("GOURAUD"), RUNS),
            "gouraud ANGLE": Case(ours("GOURAUD", weighting="ANGLE"), RUNS, before=cold),
            "flat": Case(ours("FLAT"), RUNS, before=cold),
            "io_floor": Case(together(floor), RUNS),
            "cycles": Case(cycles_bake, CYCLES_RUNS, before=activate_cycles_target(mesh)),
        }
    )
    progress(f"{label}: timing the I/O floor's parts and the Gouraud bake's stages")
    floor_runs = interleaved_runs({name: Case(part, RUNS) for name, part in floor.items()})
    stage_runs = stage_breakdown(addon, obj, RUNS, cold)
    result = MeshResult(
        label,
        len(mesh.vertices),
        len(mesh.loops),
        len(mesh.polygons),
        build_s,
        runs,
        floor_runs,
        stage_runs,
        check_results(mesh, output_names(addon)),
    )
    remove_object(obj)
    return result
