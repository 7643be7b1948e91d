"""What every part of the benchmark stands on: the start-up (a throwaway Blender user folder,
the built zip installed), output capture, timing, interleaved runs, the machine's load, and
the installed add-on's modules and pipeline stages.

Import it before anything imports ``bpy``: it points Blender at the throwaway user folder.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
DIST_DIR = REPO_ROOT / "dist"
EXTENSION_ID = "shading_models"
REPO_ID = "user_default"
ADDON_MODULE = f"bl_ext.{REPO_ID}.{EXTENSION_ID}"

# --- a throwaway user folder, before bpy is imported (tools/blender_env.py) ----------------
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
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


def median_of(runs: dict[str, list[float]]) -> dict[str, float]:
    return {name: statistics.median(times) for name, times in runs.items()}


# --- the installed add-on's pipeline stages ------------------------------------------------
def addon_module(addon: ModuleType, name: str) -> ModuleType:
    """A module of the installed add-on (``addon.targets.image``), not of the repo's sources."""
    return importlib.import_module(f"{addon.__name__}.{name}")


def make_cold(addon: ModuleType, mesh) -> Callable[[], None]:
    """Before a cold run (untimed): forget what an earlier bake of ``mesh`` left behind, the
    add-on's rasterised UV layouts and Blender's cached normals (``mesh.update()`` marks them
    stale: the next read computes them again, 8 ms against 0.9 ms cached at 1M faces). Every
    target is for a cold bake, the first of that mesh."""
    cache = addon_module(addon, "addon.shading.raster_cache")

    def cold() -> None:
        cache.clear()
        mesh.update()

    return cold


# Stages the bench clocks around the add-on's own: before the call, and what is left of it.
GATHER = "depsgraph and lights"
REST = "rest of the call"


def clocked_stages(addon: ModuleType, objects: list, bake: Callable[[object], list]) -> tuple[dict[str, float], list]:
    """Seconds per stage of one ``bake(inputs)`` of ``objects`` (a list of results with ``.stages``).

    Gathers the inputs first, as the operator does (``surface.gather``: depsgraph, lights,
    camera); REST is the call's time less its clocked stages: the checks a target makes
    before its clock starts, and freeing the temporaries.
    """
    surface = addon_module(addon, "addon.surface")
    start = time.perf_counter()
    inputs = surface.gather(bpy.context, objects)
    gathered = time.perf_counter()
    results = bake(inputs)
    elapsed = time.perf_counter() - gathered
    seconds = {GATHER: gathered - start}
    for result in results:
        for name, value in result.stages.items():
            seconds[name] = seconds.get(name, 0.0) + value
    seconds[REST] = elapsed - sum(r.seconds for r in results)
    return seconds, results


def stage_runs(
    addon: ModuleType, objects: list, bakes: dict[str, Callable[[object], list]], runs: int, warmup: bool = True,
    before: Callable[[], object] | None = None,
) -> tuple[dict[str, dict[str, list[float]]], dict[str, list]]:
    """Seconds per stage of every bake's ``runs`` runs (bake → stage → runs), round by round as
    :func:`interleaved_runs` takes them, after one untimed round unless ``warmup`` is off, with
    ``before`` (untimed) before each run; and each bake's last results."""
    stages: dict[str, dict[str, list[float]]] = {name: {} for name in bakes}
    last: dict[str, list] = {}
    for round_ in range(runs + warmup):
        for name, bake in bakes.items():
            if before is not None:
                before()
            seconds, last[name] = clocked_stages(addon, objects, bake)
            if round_ >= warmup:
                for stage, value in seconds.items():
                    stages[name].setdefault(stage, []).append(value)
    return stages, last


# --- machine load -------------------------------------------------------------------------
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
