"""The live re-bake benchmark: one re-bake of a ~100k-vertex grid after a change, from the
moment Live notes it to the colour attribute written, beside a plain bake through ``bpy.ops``.

Live is driven as in tests/integration/test_live.py: a change, then what Blender's timer would
call, ``live.tick()``, right away (the wait for the timer, at most a frame, is idle time, not
work). Two changes each round: a material coefficient (noted by the property's ``update``)
and the sun turned (noted by the ``depsgraph_update_post`` handler, after ``view_layer.update()``
evaluates the depsgraph as Blender does before calling it). The latency is Live's own clock,
``Session.latency``: from the first note to the attributes written; ``tick`` is the whole
callback, which also evaluates its own write so that it is not noted as a change.
"""

from __future__ import annotations

import json
import statistics
import time
from types import ModuleType

import bpy
import numpy as np
from harness import REPO_ROOT, BenchError, addon_module, cpu_seconds, others_cpu_seconds, progress, quiet, run_operator
from scene import add_grid_object, remove_object

SIDE = 317  # 317² = 100,489 vertices, the vertex bench's 100k grid
RUNS = 15
TARGET_S = 1 / 30  # a frame at 30 Hz: 33 ms
OUT_FILE = REPO_ROOT / "out" / "bench_live.json"


def _absorb(live: ModuleType) -> None:
    """Re-bake whatever another case's write left noted, untimed, so each case starts clean."""
    bpy.context.view_layer.update()
    live.tick()


def bench_live(addon: ModuleType, material) -> dict:
    live = addon_module(addon, "addon.live")
    obj = add_grid_object("Grid live", SIDE, material)
    sun = bpy.data.objects["Sun"]
    settings = material.shading_models
    kd = settings.kd
    with quiet():
        session = live.start(bpy.context, in_background=True)
    progress(f"live: {len(obj.data.vertices):,} vertices; {RUNS} rounds")
    began, cpu_before = time.perf_counter(), cpu_seconds()
    runs: dict[str, list[float]] = {"coefficient": [], "light": [], "tick": [], "plain bake": []}
    stages: dict[str, list[float]] = {}
    try:
        for round_ in range(RUNS + 1):  # round 0 warms up
            timed = round_ > 0
            start = time.perf_counter()
            run_operator(bpy.ops.shading_models.bake, model="GOURAUD", name="Plain")
            plain = time.perf_counter() - start
            _absorb(live)  # the plain bake wrote to the mesh: a change Live re-bakes for

            bakes = session.bakes
            settings.kd = 0.5 + 0.02 * (round_ % 10)  # a slider step
            start = time.perf_counter()
            live.tick()
            tick = time.perf_counter() - start
            if session.bakes != bakes + 1:
                raise BenchError("a coefficient change did not re-bake once")
            coefficient = session.latency
            for stage, seconds in session.stages.items():
                if timed:
                    stages.setdefault(stage, []).append(seconds)

            sun.rotation_euler.z += 0.05
            bpy.context.view_layer.update()  # Blender evaluates, then calls the handler
            if not session.dirty:
                raise BenchError("turning the sun was not noted")
            live.tick()
            if timed:
                for name, value in (("coefficient", coefficient), ("light", session.latency), ("tick", tick),
                                    ("plain bake", plain)):
                    runs[name].append(value)
        check(obj, live)
    finally:
        live.stop()
        settings.kd = kd
        remove_object(obj)
    medians = {name: statistics.median(times) for name, times in runs.items()}
    load = {"others_cpu_s": others_cpu_seconds(cpu_before), "run_s": time.perf_counter() - began}
    return {
        "load": load,
        "vertices": SIDE * SIDE, "runs": RUNS, "seconds": runs, "medians": medians,
        "stage_medians": {stage: statistics.median(times) for stage, times in stages.items()},
        "target_s": TARGET_S, "met": medians["coefficient"] <= TARGET_S,
    }


def check(obj, live: ModuleType) -> None:
    """Live's attribute is what a plain bake writes: a bench that times a no-op is worse than none."""
    name = live.options(bpy.context.scene).output_name
    run_operator(bpy.ops.shading_models.bake, model="GOURAUD", name="Plain")
    values = {}
    for attribute in (name, "Plain"):
        data = obj.data.color_attributes[attribute].data
        values[attribute] = np.empty(len(data) * 4, np.float32)
        data.foreach_get("color", values[attribute])
    if not np.array_equal(values[name], values["Plain"]) or not values[name].reshape(-1, 4)[:, :3].mean() > 0:
        raise BenchError(f"Live's '{name}' differs from a plain bake of the same state, or is black")


def format_report(result: dict) -> str:
    m = result["medians"]
    lines = [
        f"Live re-bake, {result['vertices']:,} vertices (Gouraud, colour attribute), median of {result['runs']}:",
        f"  after a coefficient change  {1000 * m['coefficient']:7.1f} ms  (noted → attribute written)",
        f"  after the sun turned        {1000 * m['light']:7.1f} ms  (handler → attribute written)",
        f"  the whole timer callback    {1000 * m['tick']:7.1f} ms  (and its own write evaluated)",
        f"  plain bake via bpy.ops      {1000 * m['plain bake']:7.1f} ms  "
        f"(live / plain: {m['coefficient'] / m['plain bake']:.2f})",
        "  by stage: " + ", ".join(f"{stage} {1000 * s:.1f}" for stage, s in result["stage_medians"].items()) + " ms",
        f"  load: other processes took {_cpu(result['load']['others_cpu_s'])} core-seconds in these "
        f"{result['load']['run_s']:.1f} s (2 cores)",
        f"  target: a re-bake after a coefficient change ≤ {1000 * result['target_s']:.0f} ms: "
        f"{'PASS' if result['met'] else 'MISS'}",
    ]
    return "\n".join(lines)


def _cpu(seconds: float | None) -> str:
    return "?" if seconds is None else f"{seconds:.1f}"


def main(addon: ModuleType, material) -> dict:
    """Bench, print and write ``out/bench_live.json``; called from bench.py."""
    result = bench_live(addon, material)
    print("\n" + format_report(result))
    OUT_FILE.parent.mkdir(parents=True, exist_ok=True)
    OUT_FILE.write_text(json.dumps(result, indent=2) + "\n")
    return result

