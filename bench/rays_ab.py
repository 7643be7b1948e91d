#!/usr/bin/env python3
"""The ray caster, this checkout's against an earlier commit's, on the rays the bench casts.

    .venv/bin/python bench/rays_ab.py                       against BEFORE, every part
    .venv/bin/python bench/rays_ab.py --old REF --rounds 5 --parts sun ao --threads 1
    .venv/bin/python bench/rays_ab.py --record              record the inputs again

Inputs: bench/shadows.py's scenes baked once each through the installed extension (``make
build``) while its ``visibility.CastFactors`` records every call (the sample positions and
normals, the lights, the occluders): the grid of 100,489 vertices with its box under the sun
(``sun``), under a point light (``point``), with ambient occlusion of 16 rays within 0.5
(``ao``), and the 1024² Phong image of the sphere over its floor under the sun (``image``).
They are kept in out/rays_inputs.npz; the A/B itself needs no Blender.

The other core is ``addon/shading`` as git holds it at ``--old`` (``git archive``, as
shading_ab.py). Each part, per core: "set-up" (the ray families: ``visibility.family`` per
light, the Occlusion) and "cast" (the CastFactors over every recorded chunk, in order).
Rounds take old, new, new, old after an untimed warm-up of each; printed: the medians of
wall and CPU seconds (this process), new/old and the range of each round's ratio, the load
before and after, and whether the two cores' visibility and occlusion are bit-identical.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.append(str(REPO_ROOT))  # after bench/: nothing of the root shadows its modules

BEFORE = "e623216"  # main with issue 23's ray caster as it first landed
PARTS = ("sun", "point", "ao", "image")
INPUTS = REPO_ROOT / "out" / "rays_inputs.npz"


# --- recording (under Blender) -------------------------------------------------------------
def record() -> None:
    """Bake bench/shadows.py's scenes once each, recording what the ray caster was asked."""
    import harness  # first: a throwaway user folder before bpy is imported

    # isort: split
    import bpy
    import scene
    import shadows

    addon = harness.install_extension(harness.find_zip())
    shadows.ADDON = addon
    visibility = harness.addon_module(addon, "addon.shading.visibility")
    original = visibility.CastFactors.__call__
    calls: list = []

    def recording(self, positions, normals):
        calls.append((self, np.array(positions, np.float64), np.array(normals, np.float64)))
        return original(self, positions, normals)

    visibility.CastFactors.__call__ = recording
    saved: dict[str, np.ndarray] = {}

    def keep(part: str, bake) -> None:
        calls.clear()
        bake()
        factors = calls[0][0]
        occluders = factors.occluders
        saved[f"{part}/points"], saved[f"{part}/corners"] = occluders.points, occluders.corners
        lights = factors.lighting.lights
        saved[f"{part}/kinds"] = np.array([light.kind for light in lights])
        saved[f"{part}/positions"] = np.array([light.position for light in lights], np.float64).reshape(-1, 3)
        saved[f"{part}/axes"] = np.array([light.axis for light in lights], np.float64).reshape(-1, 3)
        saved[f"{part}/casts"] = np.array([family is not None for family in factors.shadows])
        occlusion = factors.occlusion
        saved[f"{part}/occlusion"] = np.array([] if occlusion is None else
                                              [occlusion.samples, occlusion.distance, occlusion.ambient, occlusion.term])
        chunks = sorted(calls, key=lambda call: tuple(call[1][0]) if len(call[1]) else ())  # threads: any order
        saved[f"{part}/chunks"] = np.array([len(call[1]) for call in chunks])
        saved[f"{part}/samples"] = np.concatenate([call[1] for call in chunks])
        saved[f"{part}/normals"] = np.concatenate([call[2] for call in chunks])
        harness.progress(f"rays_ab: {part}: {len(chunks)} chunks, {sum(len(c[1]) for c in chunks):,} samples, "
                         f"{len(occluders):,} occluders")

    material = scene.setup_scene()
    grid = scene.add_grid_object("Shadow grid", shadows.SIDE, material)
    box = shadows.box_over(0.6, 0.6)
    box.data.materials.append(material)
    common = {"model": "GOURAUD", "name": "Rays"}
    scene.select_only(grid)
    keep("sun", shadows.bake(**common, shadows=True))
    keep("ao", shadows.bake(**common, ambient_occlusion=True, ao_samples=16, ao_distance=0.5))
    sun = bpy.data.objects["Sun"]
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.location = (0.3, -0.2, 2.0)
    bpy.context.scene.collection.objects.link(lamp)
    sun.hide_render = True
    scene.select_only(grid)
    keep("point", shadows.bake(**common, shadows=True))
    sun.hide_render = False
    bpy.data.objects.remove(lamp)
    scene.remove_object(box)
    scene.remove_object(grid)
    sphere = scene.add_sphere_object("Shadow sphere", *shadows.SPHERE, material)
    bpy.ops.mesh.primitive_plane_add(size=6.0, location=(0.0, 0.0, -1.2))
    bpy.context.object.data.materials.append(material)
    scene.select_only(sphere)
    keep("image", shadows.bake(model="PHONG", target="IMAGE", name="Shadows", resolution=shadows.IMAGE_SIZE,
                               shadows=True))
    INPUTS.parent.mkdir(parents=True, exist_ok=True)
    np.savez(INPUTS, **saved)
    visibility.CastFactors.__call__ = original


# --- the A/B (numpy alone) -----------------------------------------------------------------
def load_core(ref: str | None):
    from shading_ab import load_core as load

    return load(ref)


@dataclasses.dataclass
class Part:
    """One recorded bake's inputs."""

    points: np.ndarray
    corners: np.ndarray
    lights: list[dict]
    casts: np.ndarray
    occlusion: np.ndarray
    chunks: list[tuple[np.ndarray, np.ndarray]]


def read_part(data, part: str) -> Part:
    get = lambda key: data[f"{part}/{key}"]  # noqa: E731
    lights = [{"kind": str(kind), "position": tuple(p), "axis": tuple(a)}
              for kind, p, a in zip(get("kinds"), get("positions"), get("axes"), strict=True)]
    bounds = np.cumsum(np.append(0, get("chunks")))
    samples, normals = get("samples"), get("normals")
    chunks = [(samples[a:b], normals[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    return Part(get("points"), get("corners"), lights, get("casts"), get("occlusion"), chunks)


def factors_of(core, part: Part):
    """The CastFactors a bake of ``part`` builds, with ``core``'s modules."""
    lighting = importlib.import_module(f"{core.__name__}.lighting")
    rays = importlib.import_module(f"{core.__name__}.rays")
    visibility = importlib.import_module(f"{core.__name__}.visibility")
    occluders = rays.Occluders(part.points, part.corners)
    lights = tuple(lighting.Light(**light) for light in part.lights)
    shadows = tuple(visibility.family(light, occluders) if casts else None
                    for light, casts in zip(lights, part.casts, strict=True))
    occlusion = None
    if len(part.occlusion):
        samples, distance, ambient, term = part.occlusion
        occlusion = visibility.Occlusion(occluders, int(samples), float(distance), bool(ambient), bool(term))
    return visibility.CastFactors(lighting.Lighting(lights=lights), shadows, occlusion, occluders)


def run_part(core, part: Part, threads: int):
    parallel = importlib.import_module(f"{core.__name__}.parallel")
    with parallel.using(threads):
        wall, cpu = time.perf_counter(), time.process_time()
        factors = factors_of(core, part)
        setup = (time.perf_counter() - wall, time.process_time() - cpu)
        wall, cpu = time.perf_counter(), time.process_time()
        out = [factors(samples, normals) for samples, normals in part.chunks]
        cast = (time.perf_counter() - wall, time.process_time() - cpu)
    return out, {"set-up": setup, "cast": cast, "total": (setup[0] + cast[0], setup[1] + cast[1])}


def same(a, b) -> bool:
    for x, y in zip(a, b, strict=True):
        for field in ("visibility", "ambient", "occlusion"):
            u, v = getattr(x, field), getattr(y, field)
            if (u is None) != (v is None) or (u is not None and not np.array_equal(u, v)):
                return False
    return True


def load() -> float:
    return os.getloadavg()[0]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--old", default=BEFORE, help=f"the git ref to compare with (default {BEFORE})")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS))
    parser.add_argument("--threads", type=int, default=1, help="the bake's threads option (0: every core)")
    parser.add_argument("--record", action="store_true", help="record the inputs again (needs bpy and make build)")
    args = parser.parse_args()
    if args.record or not INPUTS.exists():
        record()
        if args.record:
            return 0
    data = np.load(INPUTS)
    new, old = load_core(None), load_core(args.old)
    print(f"rays_ab: {old.__name__} against this checkout, {args.rounds} rounds, threads={args.threads}, "
          f"load {load():.2f}")
    for name in args.parts:
        part = read_part(data, name)
        times = {old: [], new: []}
        outputs = {}
        for core in (old, new):  # warm-up
            outputs[core], _ = run_part(core, part, args.threads)
        for _ in range(args.rounds):
            for core in (old, new, new, old):
                times[core].append(run_part(core, part, args.threads)[1])
        samples = sum(len(s) for s, _ in part.chunks)
        print(f"\n{name}: {samples:,} samples in {len(part.chunks)} chunks, {len(part.corners):,} occluders; "
              f"bit-identical: {same(outputs[old], outputs[new])}")
        for stage in ("set-up", "cast", "total"):
            for k, what in enumerate(("wall", "CPU")):
                o = [t[stage][k] for t in times[old]]
                n = [t[stage][k] for t in times[new]]
                ratios = [b / a if a else float("nan") for a, b in zip(o[0::2] + o[1::2], n[0::2] + n[1::2], strict=True)]
                print(f"  {stage:<7} {what:<4} old {statistics.median(o):7.3f} s  new {statistics.median(n):7.3f} s  "
                      f"new/old {statistics.median(n) / statistics.median(o):5.2f} "
                      f"({min(ratios):.2f}–{max(ratios):.2f})")
    print(f"\nload {load():.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
