"""The report: the tables, the targets with PASS/MISS, and ``out/bench.json``.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from harness import REPO_ROOT
from image import (
    IMAGE_MARGIN,
    IMAGE_MODELS,
    IMAGE_SIZES,
    MEMORY_MODELS,
    MEMORY_SIZE,
    OWN_STAGES,
    WARM,
    WORK,
    ImageBench,
    ImageSizeResult,
)
from vertex import CYCLES_RUNS, GRIDS, RUNS, MeshResult

OUT_FILE = REPO_ROOT / "out" / "bench.json"
# Issue #14's targets, all on cold bakes (harness.make_cold before each timed run).
TARGET_SPEEDUP_100K = 40.0  # Gouraud at least this many times faster than Cycles at 100k
TARGET_GOURAUD_1M_S = 0.12
TARGET_ANGLE_1M_S = 0.15  # the same bake with ANGLE weighting
TARGET_PHONG_SPEEDUP = {1024: 6.0, 4096: 20.0}  # Phong at least this many times faster than Cycles' image bake
TARGET_FAST_OWN_WORK = 0.7  # fast Phong's own work (image.OWN_STAGES) at most this fraction of Phong's
TARGET_MEMORY_GIB = 1.5  # a 4096² bake's peak above the baseline


def targets(results: dict[str, MeshResult]) -> list[dict[str, object]]:
    small, large = results["100k"], results["1M"]
    return [
        {
            "target": f"Gouraud >= {TARGET_SPEEDUP_100K:g}x faster than Cycles at 100k vertices",
            "value": f"{small.ratio:.1f}x",
            "pass": small.ratio >= TARGET_SPEEDUP_100K,
        },
        {
            "target": f"1M-vertex Gouraud <= {TARGET_GOURAUD_1M_S:g} s",
            "value": f"{large.medians['gouraud']:.3f} s",
            "pass": large.medians["gouraud"] <= TARGET_GOURAUD_1M_S,
        },
        {
            "target": f"1M-vertex Gouraud, ANGLE weighting <= {TARGET_ANGLE_1M_S:g} s",
            "value": f"{large.medians['gouraud ANGLE']:.3f} s",
            "pass": large.medians["gouraud ANGLE"] <= TARGET_ANGLE_1M_S,
        },
    ]


def image_targets(bench: ImageBench) -> list[dict[str, object]]:
    small = bench.at(1024)
    fast = small.fast_over_phong()
    worst = max(bench.memory_mib, key=bench.memory_mib.get)
    speedups = [
        {
            "target": f"cold Phong >= {goal:g}x faster than Cycles' image bake at {size}²",
            "value": f"{bench.at(size).ratios['phong']:.1f}x",
            "pass": bench.at(size).ratios["phong"] >= goal,
        }
        for size, goal in TARGET_PHONG_SPEEDUP.items()
    ]
    return [
        *speedups,
        {
            "target": f"fast Phong's own work ({' + '.join(OWN_STAGES)}) <= {TARGET_FAST_OWN_WORK:g}x Phong's at 1024²",
            "value": f"{fast['own_work']:.2f} (whole bakes: {fast['whole_bake']:.2f} by stages, "
            f"{fast['operator']:.2f} by the operator)",
            "pass": fast["own_work"] <= TARGET_FAST_OWN_WORK,
        },
        {
            "target": f"a {MEMORY_SIZE}² bake < {TARGET_MEMORY_GIB:g} GiB above the baseline memory "
            f"(the larger of {' and '.join(IMAGE_MODELS[m] for m in MEMORY_MODELS)})",
            "value": f"{bench.memory_mib[worst]:.0f} MiB ({worst})",
            "pass": bench.memory_mib[worst] < TARGET_MEMORY_GIB * 1024,
        },
    ]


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
        "Cycles/ours = Cycles s / Gouraud s (cold); cold: no cached normals or layouts (harness.make_cold),",
        "warm: right after another bake of the mesh",
        "",
        f"{'mesh':<6}{'vertices':>11}{'Gouraud s':>11}{'warm s':>9}{'ANGLE s':>9}{'flat s':>9}{'I/O floor s':>13}"
        f"{'Cycles s':>10}{'Cycles/ours':>13}",
    ]
    for r in results.values():
        m = r.medians
        lines.append(
            f"{r.mesh:<6}{r.vertices:>11,}{m['gouraud']:>11.4f}{m['gouraud warm']:>9.4f}{m['gouraud ANGLE']:>9.4f}"
            f"{m['flat']:>9.4f}{m['io_floor']:>13.4f}{m['cycles']:>10.3f}{r.ratio:>12.1f}x"
        )
    lines += ["", "targets:"]
    lines += [f"  {'PASS' if g['pass'] else 'MISS'}  {g['target']}: {g['value']}" for g in goals]
    lines += ["", *format_parts("I/O floor by part", [(r.mesh, r.floor_medians) for r in results.values()])]
    lines += ["", *format_stages(list(results.values()))]
    return "\n".join(lines)


def format_parts(title: str, columns: list[tuple[str, dict[str, float]]], runs: int = RUNS) -> list[str]:
    """Named parts down, one (milliseconds, share of the column's sum) pair per column across."""
    wide = [(label, parts, part_width(label)) for label, parts in columns]
    lines = [f"{title}, median of {runs}:", header_row([label for label, _ in columns])]
    for name in columns[0][1]:
        lines.append(
            f"  {name:<22}" + "".join(f"{1e3 * p[name]:>{w}.2f}{p[name] / sum(p.values()):>7.0%}" for _, p, w in wide)
        )
    lines.append(f"  {'sum':<22}" + "".join(f"{1e3 * sum(p.values()):>{w}.2f}{'':>7}" for _, p, w in wide))
    return lines


def header_row(labels: list[str]) -> str:
    return f"  {'part':<22}" + "".join(f"{label + ' ms':>{part_width(label)}}{'share':>7}" for label in labels)


def operator_row(seconds: list[float], labels: list[str]) -> str:
    """The operator's median beside a table of parts (its bakes are separate runs)."""
    return f"  {'operator':<22}" + "".join(f"{1e3 * t:>{part_width(label)}.2f}{'':>7}" for t, label in zip(seconds, labels, strict=True))


def part_width(label: str) -> int:
    """Each column of milliseconds as wide as its label ("fast Phong ms"), at least 10."""
    return max(10, len(label) + 4)


def format_stages(results: list[MeshResult]) -> list[str]:
    """The Gouraud bake's stages per mesh, and the operator's own time to compare."""
    lines = format_parts("Gouraud bake by stage (the add-on's internals)", [(r.mesh, r.stage_medians) for r in results])
    lines.append(operator_row([r.medians["gouraud"] for r in results], [r.mesh for r in results]))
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
        lines.append(
            f"{'  Phong warm':<14}{r.medians[WARM]:>{widths['FLAT'] + widths['GOURAUD'] + widths['PHONG']}.3f}"
            f"  (cold {r.medians['phong']:.3f}: the raster cache serves the layout)"
        )
    lines += ["", "image targets:"]
    lines += [f"  {'PASS' if g['pass'] else 'MISS'}  {g['target']}: {g['value']}" for g in goals]
    for r, runs in zip(bench.sizes, IMAGE_SIZES.values(), strict=True):
        columns = [(IMAGE_MODELS[model], r.stage_medians[model.lower()]) for model in IMAGE_MODELS]
        operator = operator_row([r.medians[model.lower()] for model in IMAGE_MODELS], list(IMAGE_MODELS.values()))
        lines += ["", *format_parts(f"{r.size}² image bake by stage (the add-on's image target)", columns, runs.stages)]
        lines += [operator, "", *format_work(r, runs.stages, operator)]
        lines.append(
            f"  ({r.texels['covered']:,} texels covered, {r.texels['margin']:,} grown by the margin; "
            f"Cycles {1e3 * r.medians['cycles']:.0f} ms)"
        )
    lines += ["", f"peak memory above the baseline, one {MEMORY_SIZE}² operator bake into a new image ({bench.memory_method}):"]
    lines += [f"  {IMAGE_MODELS[model]:<12}{bench.memory_mib[model.lower()]:>8.0f} MiB" for model in MEMORY_MODELS]
    return "\n".join(lines)


def format_work(r: ImageSizeResult, runs: int, operator: str) -> list[str]:
    """Each model's own work (OWN_STAGES) against the stages every model shares, and fast
    Phong's over Phong's: medians of each run's sums, so a part and its whole are one run's."""
    labels = list(IMAGE_MODELS.values())
    work = [r.work_medians[model.lower()] for model in IMAGE_MODELS]
    lines = [
        f"{r.size}² each model's own work ({' + '.join(OWN_STAGES)}) and the stages all share, median of {runs} runs' sums:",
        header_row(labels),
    ]
    for part in (*WORK, "whole bake"):
        lines.append(
            f"  {part:<22}" + "".join(f"{1e3 * w[part]:>{part_width(label)}.2f}{w[part] / w['whole bake']:>7.0%}" for w, label in zip(work, labels, strict=True))
        )
    fast = r.fast_over_phong()
    lines.append(operator)
    lines.append(
        f"  fast Phong / Phong: own work {fast['own_work']:.2f}, whole bake {fast['whole_bake']:.2f} "
        f"(by the operator {fast['operator']:.2f})"
    )
    return lines


def write_json(
    info: dict, results: dict[str, MeshResult], images: ImageBench, goals: list[dict], zip_path: Path,
    memory_estimates: list[dict],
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
        "memory_estimates": memory_estimates,  # estimate beside peak, per case and size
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
            "ours": "bpy.ops.shading_models.bake(target='IMAGE', model=..., resolution=...); stages from targets.base.run(targets.image.TARGET, ...)",
            "cycles": {
                "device": "CPU",
                "samples": 1,
                "type": "DIFFUSE",
                "pass_filter": ["DIRECT"],
                "target": "IMAGE_TEXTURES",
                "image": "float, alpha, size², in an active Image Texture node; created outside the timing",
            },
            "own_stages": list(OWN_STAGES),  # a model's own work; every other stage is shared
            "memory": {"size": MEMORY_SIZE, "models": list(MEMORY_MODELS), "method": images.memory_method},
        },
        "mesh": images.mesh,
        "sizes": [
            {**asdict(r), "cycles_over_ours": r.ratios, "fast_phong_over_phong": r.fast_over_phong()} for r in images.sizes
        ],
        "memory_mib": images.memory_mib,
    }
