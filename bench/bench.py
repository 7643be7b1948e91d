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
stage by stage, through the installed add-on's own pipeline (``targets.run(targets.attribute.TARGET, …)``).

For a smooth UV sphere of 98,304 faces (from numpy, with its UV map) it times image bakes at
1024² and 4096²: ``bake(target='IMAGE')`` for each of the four models against Cycles'
``bake(type='DIFFUSE', pass_filter={'DIRECT'}, target='IMAGE_TEXTURES')``, the add-on's image
target (``targets.base.run(targets.image.TARGET, ...)``) stage by stage, and the peak memory above the baseline of a 4096² bake (Linux: VmHWM after
resetting it through /proc/self/clear_refs), and each target's memory estimate beside the
peak it reaches (``estimates.py``, each case in a fresh process).

The UV raster alone (``uv_raster.py``: this checkout's against an earlier commit's, and
``raster_boxes.py``: texel boxes against it), pure numpy on the sphere's UVs.

Prints the tables and the targets with PASS/MISS; writes everything to ``out/bench.json``.
Exits 0 when a target is missed (this is a report, not a test); non-zero only on errors.
"""


from __future__ import annotations

import sys
import time
import traceback

import estimates
import harness  # first: it points Blender at a throwaway user folder before bpy is imported
import image
import live
import raster_boxes
import report
import scene
import shadows
import uv_raster
import vertex


def main() -> int:
    started, cpu_before = time.perf_counter(), harness.cpu_seconds()
    zip_path = harness.find_zip()
    addon = harness.install_extension(zip_path)
    material = scene.setup_scene()
    if harness.ADDON_MODULE not in harness.bpy.context.preferences.addons:  # read_homefile keeps it; make sure
        raise harness.BenchError(f"{harness.ADDON_MODULE} was disabled by the scene reset")
    results = {label: vertex.bench_mesh(label, side, material, addon) for label, side in vertex.GRIDS.items()}
    live.main(addon, material)  # prints its table now, writes out/bench_live.json
    images = image.bench_images(addon)
    shadows.run(addon, scene.setup_scene())  # prints its table now, writes out/bench_shadows.json
    try:  # the raster alone: prints its tables, writes out/bench_raster.json
        uv_raster.main([])
        raster_boxes.main([])
    except SystemExit as stop:  # no git history for the earlier raster, say: the rest of the report still stands
        print(f"bench: raster comparison skipped: {stop}")
    info = harness.machine(harness.others_cpu_seconds(cpu_before), time.perf_counter() - started)
    goals, image_goals = report.targets(results), report.image_targets(images)
    print(report.format_report(info, results, goals))
    print("\n" + report.format_image_report(images, image_goals))
    memory_rows = estimates.all_cases()  # each case in a process of its own
    print("\n" + estimates.format_rows(memory_rows))
    report.write_json(info, results, images, goals + image_goals, zip_path, memory_rows)
    print(f"\nwrote {report.OUT_FILE.relative_to(harness.REPO_ROOT)}; total {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except harness.BenchError as error:
        print(f"bench: error: {error}", file=sys.stderr)
        code = 1
    except Exception:
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.exit(code)
