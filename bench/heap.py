"""Cold bakes one after another in a new process, with and without ``shading.heap.settle``.

    .venv/bin/python bench/heap.py              both cases, each in a process of its own
    .venv/bin/python bench/heap.py CASE SIDE    one case (what the loop runs): settled | unsettled

The rest of the bench times a cold bake right after Cycles' bake of the same mesh, which
frees large blocks and so leaves glibc's thresholds raised (``addon/shading/heap.py``): it
cannot see what a bake pays when nothing freed such a block before it. Here the grid's
Gouraud bake runs cold (``harness.make_cold``) again and again with nothing between, in a
fresh process per case; "unsettled" replaces the installed add-on's ``heap.settle`` with a
no-op first. It prints the median time and page faults (``ru_minflt``) of a bake.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

CASES = ("unsettled", "settled")
SIDES = (317, 1001)  # the bench's 100k and 1M grids
RUNS = 11


def run_case(case: str, side: int) -> dict:
    import resource
    import statistics
    import time

    import harness
    import scene
    import vertex

    addon = harness.install_extension(harness.find_zip())
    if case == "unsettled":
        harness.addon_module(addon, "addon.shading.heap").settle = lambda: None
    obj = scene.add_grid_object("Grid", side, scene.setup_scene())
    cold, bake = harness.make_cold(addon, obj.data), vertex.ours("GOURAUD")
    seconds, faults = [], []
    for round_ in range(RUNS + 2):  # two untimed: the first bakes grow the heap
        cold()
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        start = time.perf_counter()
        bake()
        if round_ >= 2:
            seconds.append(time.perf_counter() - start)
            faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
    return {"case": case, "vertices": side * side, "median_ms": 1000 * statistics.median(seconds),
            "faults": statistics.median(faults)}


def all_cases() -> list[dict]:
    rows = []
    for side in SIDES:
        for case in CASES:
            done = subprocess.run([sys.executable, __file__, case, str(side)], capture_output=True, text=True)
            if done.returncode:
                raise RuntimeError(f"bench/heap.py {case} {side} failed:\n{done.stderr[-2000:]}")
            rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return rows


def main(argv: list[str]) -> int:
    if argv:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        print(json.dumps(run_case(argv[0], int(argv[1]))))
        return 0
    print("Cold Gouraud bakes one after another, a new process per case (median of "
          f"{RUNS}):\n\n| vertices | case | ms | page faults |\n|---|---|---|---|")
    for row in all_cases():
        print(f"| {row['vertices']:,} | {row['case']} | {row['median_ms']:.1f} | {row['faults']:,.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
