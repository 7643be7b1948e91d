"""The UV raster alone, today's against an earlier one, on the bench sphere's UVs (no Blender).

    .venv/bin/python bench/uv_raster.py                 1024² and 4096², against BEFORE
    .venv/bin/python bench/uv_raster.py --old REF       against addon/shading/raster.py at REF
    .venv/bin/python bench/uv_raster.py --rounds 9 --sizes 1024

The sphere is ``scene.py``'s (``sphere.py``: 384 × 256, 195,840 loop triangles). The other
raster is ``addon/shading/raster.py`` as git holds it at ``--old`` (default :data:`BEFORE`,
the last commit with the raster that planned every row one by one), loaded beside today's.
Both must give the same samples in the same order, bit for bit (each stream's texels,
triangles and weights hashed in order): a difference stops the run.

Then rounds, each timing old, new, new, old (so a drift in the machine's load falls on both
alike) after one untimed warm-up run of each: the constructor ("set-up") and the blocks'
samples one after another on one thread ("blocks"), wall and this process's CPU seconds,
and the whole raster on the pool's threads (the bake's way: blocks on both cores) as wall
time. Printed: medians, new/old of the medians, the range over rounds of each round's
ratio, and the 1-minute load average before and after each size. Writes
``out/bench_raster.json``. Other processes share the 2 cores: only ratios measured in the
same run mean anything.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(REPO_ROOT))  # after bench/: nothing of the root shadows its modules
from sphere import sphere_uv_triangles  # noqa: E402  (bench/ is on the path: this script's folder)

from addon.shading import parallel  # noqa: E402
from addon.shading import raster as new_raster  # noqa: E402

BEFORE = "e7582d3"  # main before row tables: every (triangle, row) planned and gathered
SEGMENTS, RINGS = 384, 256
OUT_FILE = REPO_ROOT / "out" / "bench_raster.json"


def old_raster(ref: str):
    """``addon/shading/raster.py`` at git ``ref``, as a module of the package (its relative
    imports resolve to today's ``mesh`` and ``parallel``)."""
    try:
        source = subprocess.run(["git", "-C", str(REPO_ROOT), "show", f"{ref}:addon/shading/raster.py"],
                                check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        raise SystemExit(f"uv_raster: cannot read addon/shading/raster.py at {ref!r} from git ({error}): "
                         "pass --old with a commit this checkout has") from None
    spec = importlib.util.spec_from_loader("addon.shading._raster_before", loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "addon.shading"
    sys.modules[spec.name] = module  # dataclasses look their module up there
    exec(compile(source, f"{ref}:addon/shading/raster.py", "exec"), module.__dict__)
    return module


def digest(module, uv: np.ndarray, size: int) -> tuple[int, str]:
    """Samples and a hash of their texels, triangles and weights, each in stream order."""
    hashes = [hashlib.blake2b(digest_size=16) for _ in range(3)]
    count = 0
    for chunk in module.UVRaster(uv, size, size).chunks():
        count += len(chunk)
        for h, values in zip(hashes, (chunk.texel, chunk.triangle, chunk.bary), strict=True):
            h.update(np.ascontiguousarray(values).tobytes())
    return count, "".join(h.hexdigest() for h in hashes)


def one_thread(module, uv: np.ndarray, size: int) -> dict[str, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    raster = module.UVRaster(uv, size, size)
    set_up = (time.perf_counter() - wall, time.process_time() - cpu)
    for block in raster.blocks():
        raster.block_samples(block)
    return {"set-up wall": set_up[0], "set-up cpu": set_up[1],
            "blocks wall": time.perf_counter() - wall - set_up[0], "blocks cpu": time.process_time() - cpu - set_up[1],
            "total wall": time.perf_counter() - wall, "total cpu": time.process_time() - cpu}


def on_threads(module, uv: np.ndarray, size: int) -> float:
    wall = time.perf_counter()
    raster = module.UVRaster(uv, size, size)
    for _ in parallel.ordered(raster.block_samples, raster.blocks()):
        pass
    return time.perf_counter() - wall


def bench_size(modules: dict, uv: np.ndarray, size: int, rounds: int) -> dict:
    counts = {name: digest(module, uv, size) for name, module in modules.items()}
    if len(set(counts.values())) != 1:
        raise SystemExit(f"uv_raster: at {size}² the rasters differ: {counts}")
    load_before = os.getloadavg()[0]
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in modules}
    for module in modules.values():  # warm-up
        with parallel.using(1):
            one_thread(module, uv, size)
    for _ in range(rounds):
        for name in ("old", "new", "new", "old"):
            with parallel.using(1):
                run = one_thread(modules[name], uv, size)
            with parallel.using(0):
                run["threads wall"] = on_threads(modules[name], uv, size)
            runs[name].append(run)
    keys = list(runs["old"][0])
    medians = {name: {k: statistics.median(r[k] for r in runs[name]) for k in keys} for name in runs}
    # Each round's ratio: the mean of its two new runs over the mean of its two old ones.
    per_round = {k: [(runs["new"][2 * i][k] + runs["new"][2 * i + 1][k]) / (runs["old"][2 * i][k] + runs["old"][2 * i + 1][k])
                     for i in range(rounds)] for k in keys}
    return {"size": size, "samples": counts["new"][0], "identical": True, "rounds": rounds,
            "load_before": load_before, "load_after": os.getloadavg()[0], "runs": runs, "medians": medians,
            "new_over_old": {k: medians["new"][k] / medians["old"][k] for k in keys},
            "round_ratio_range": {k: (min(v), max(v)) for k, v in per_round.items()}}


def format_size(result: dict) -> str:
    lines = [f"{result['size']}²: {result['samples']:,} samples, identical; {result['rounds']} rounds (old new new old), "
             f"load {result['load_before']:.2f} before, {result['load_after']:.2f} after",
             f"  {'ms':<14}{'old':>8}{'new':>8}{'new/old':>9}  per round"]
    for key, ratio in result["new_over_old"].items():
        low, high = result["round_ratio_range"][key]
        lines.append(f"  {key:<14}{1e3 * result['medians']['old'][key]:>8.1f}{1e3 * result['medians']['new'][key]:>8.1f}"
                     f"{ratio:>9.2f}  {low:.2f}–{high:.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default=BEFORE, help=f"git commit of the raster to compare with (default {BEFORE})")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096])
    args = parser.parse_args(argv)
    uv = sphere_uv_triangles(SEGMENTS, RINGS)
    modules = {"old": old_raster(args.old), "new": new_raster}
    print(f"UV raster: the bench sphere's {len(uv):,} UV triangles, {args.old} (old) against this checkout (new); "
          f"{os.cpu_count()} cores, numpy {np.__version__}")
    results = []
    for size in args.sizes:
        results.append(bench_size(modules, uv, size, max(args.rounds, 1) if size <= 2048 else max(args.rounds // 2, 1)))
        print(format_size(results[-1]), flush=True)
    OUT_FILE.parent.mkdir(exist_ok=True)
    OUT_FILE.write_text(json.dumps({"old": args.old, "machine": {"cores": os.cpu_count(), "platform": platform.platform(),
                                                                  "numpy": np.__version__},
                                    "triangles": len(uv), "sizes": results}, indent=1))
    print(f"wrote {OUT_FILE.relative_to(REPO_ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
