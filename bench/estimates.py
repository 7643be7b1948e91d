"""Each target's memory estimate beside the peak it reaches, case by case.

    .venv/bin/python bench/estimates.py            all cases, each in a fresh process
    .venv/bin/python bench/estimates.py CASE SIZE  one case (what the loop runs)

A case runs in a process of its own, so no earlier case's freed memory hides in its
baseline: the scene is built (the bench's UV sphere, 24,576 faces), the resident memory
noted, /proc/self/clear_refs reset, the operator run, and VmHWM read (``memory.py``). The
estimate is the installed add-on's own (``addon/targets/memory.py``), the one its
operators check before they allocate. The rule (issue "Nothing lost"): estimate within
1.25× of the peak, and not below it, from 2048² up (below that the fixed part dominates).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

CASES = {  # name: (operator, options, existing image?, its depth float?)
    "float": ("bake", {"float_image": True}, None),
    "8-bit": ("bake", {"float_image": False}, None),
    "8-bit into existing": ("bake", {"float_image": False}, False),
    "float + EXR half": ("bake", {"float_image": True, "filepath": "{tmp}/a.exr"}, None),
    "float + PNG 16": ("bake", {"float_image": True, "filepath": "{tmp}/a.png", "file_depth": "16"}, None),
    "8-bit + PNG 8": ("bake", {"float_image": False, "filepath": "{tmp}/a.png"}, None),
    "Gouraud colour attribute, grid": ("attribute", {"model": "GOURAUD"}, None),
    "Flat colour attribute, grid": ("attribute", {"model": "FLAT"}, None),
    "preview, 4 models": ("preview", {}, None),
    "preview, 4 models + 3 extras": ("preview", {"extras": {"DIFFERENCE", "FAST_PHONG_ERROR", "MACH_BANDS"}}, None),
}
SIZES = (2048, 4096)
WITHIN = 1.25


def run_case(name: str, size: int) -> dict:
    """In this process: build the scene, run the case, return peak and estimate in MiB."""
    import tempfile

    import harness
    import memory
    import scene

    addon = harness.install_extension(harness.find_zip())
    material = scene.setup_scene()
    operator, options, existing = CASES[name]
    if operator == "attribute":  # size is the grid's side: size² vertices
        grid = scene.add_grid_object("Grid", size // 4 + 1, material)
        scene.select_only(grid)
        mesh = grid.data
        bpy = harness.bpy
        attribute = harness.addon_module(addon, "addon.targets.attribute")
        per_vertex = attribute.surely_one_per_vertex(grid, attribute.AttributeOptions(**options))  # as the operator judges
        needed = harness.addon_module(addon, "addon.targets.memory").attribute_bake_bytes(
            [(len(mesh.vertices), len(mesh.loops))], per_vertex=per_vertex)
        peak, how = memory.peak_memory_mib(lambda: harness.run_operator(bpy.ops.shading_models.bake, **options))
        return {"case": f"{name} {len(mesh.vertices):,} vertices", "size": size, "peak_mib": peak,
                "estimate_mib": needed / 2**20, "measured": how}
    sphere = scene.add_sphere_object("Sphere", 192, 128, material)
    scene.select_only(sphere)
    bpy, estimate = harness.bpy, harness.addon_module(addon, "addon.targets.memory")
    options = dict(options)
    with tempfile.TemporaryDirectory() as tmp:
        if "filepath" in options:
            options["filepath"] = options["filepath"].format(tmp=tmp)
        if operator == "bake":
            if existing is not None:
                image = bpy.data.images.new("Target", size, size, float_buffer=existing)
                image.pixels.foreach_set([0.5] * (size * size * 4))
            options.update(target="IMAGE", model="PHONG", name="Target", resolution=size)
            fmt = {".exr": ("OPEN_EXR", "HALF"), ".png": ("PNG", options.get("file_depth", "8"))}
            files = [fmt[Path(options["filepath"]).suffix] if "filepath" in options else None]
            uv = harness.addon_module(addon, "addon.blender.images").corner_uvs(sphere.data, "UVMap")
            starts = harness.addon_module(addon, "addon.blender.scene").face_start_array(sphere.data)
            covered = [int(min(estimate.face_uv_area(uv, starts), 1.0) * size * size)]  # as the image target plans it
            needed = estimate.image_bake_bytes(
                size * size, [(options["float_image"] if existing is None else existing, existing is not None)], files,
                covered,
            )
            run = lambda: harness.run_operator(bpy.ops.shading_models.bake, **options)  # noqa: E731
        else:
            width = size // 2
            render = bpy.context.scene.render
            pixels = width * max(round(width * render.resolution_y / render.resolution_x), 1)
            needed = estimate.preview_bytes(pixels, 4, len(options.get("extras", ())))
            options.update(resolution=width)
            run = lambda: harness.run_operator(bpy.ops.shading_models.preview, **options)  # noqa: E731
        peak, how = memory.peak_memory_mib(run)
    return {"case": name, "size": size, "peak_mib": peak, "estimate_mib": needed / 2**20, "measured": how}


def all_cases() -> list[dict]:
    """Every case at every size, each in a fresh process of this script."""
    rows = []
    for size in SIZES:
        for name in CASES:
            done = subprocess.run(
                [sys.executable, __file__, name, str(size)], capture_output=True, text=True, timeout=600, check=False
            )
            line = next((x for x in done.stdout.splitlines() if x.startswith("{")), None)
            if done.returncode != 0 or line is None:
                raise RuntimeError(f"memory case {name!r} at {size} failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
            rows.append(json.loads(line))
    return rows


def format_rows(rows: list[dict]) -> str:
    lines = ["memory: estimate beside the peak above the baseline (each case in a fresh process)",
             f"{'case':44s} {'size':>6s} {'peak MiB':>9s} {'estimate':>9s} {'ratio':>6s}"]
    for r in rows:
        ratio = r["estimate_mib"] / r["peak_mib"] if r["peak_mib"] > 0 else float("inf")
        verdict = "ok" if 1.0 <= ratio <= WITHIN else ("LOW" if ratio < 1.0 else "HIGH")
        lines.append(f"{r['case']:44s} {r['size']:>6d} {r['peak_mib']:9.0f} {r['estimate_mib']:9.0f} {ratio:6.2f} {verdict}")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) == 3:
        print(json.dumps(run_case(sys.argv[1], int(sys.argv[2]))), flush=True)
        sys.modules["harness"].blender_env.leave(0)
    else:
        print(format_rows(all_cases()))
