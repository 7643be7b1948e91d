"""The numpy core's bake stages, this checkout's against an earlier commit's, without Blender.

    .venv/bin/python bench/shading_ab.py                   against BEFORE, every part
    .venv/bin/python bench/shading_ab.py --old REF --rounds 7 --parts phong fast_phong

The other core is ``addon/shading`` as git holds it at ``--old`` (``git archive`` into a
temporary folder, imported as a package of its own beside today's). Both run on the same
inputs: the bench sphere (``sphere.py``: 195,840 loop triangles) at 1024² for the image
stages, and the 1001² displaced grid of ``scene.py`` (1,002,001 vertices) for the vertex
stages; one sun at ``scene.py``'s angle, its perspective camera, the default material.

Parts (each one thread, CPU seconds of this process, and wall seconds):

- ``normals``: UNIFORM vertex normals of the 1M grid (the bake's "normals" stage);
- ``gouraud``: the grid lit at its vertices (the attribute target's "shading" stage);
- ``flat``, ``gouraud_image``, ``phong``, ``fast_phong``: each model's "model set-up"
  (its ``Shader``, told each triangle's texels as the image target tells it where the core
  has ``Surface.samples_per_triangle``) and "shading" (the shader over every chunk of the
  sphere's raster, rasterised once beforehand, outside the timing); ``fast_phong_taylor``:
  fast Phong not told the texels, so the polynomials on every triangle (as before #24);
- ``store``: the image target's storing of 1024² texels (``opaque_rgba``, the scatter into
  the RGBA buffer and the coverage mask) from the Phong colours.

Rounds take old, new, new, old (a drift in the load falls on both alike) after one untimed
warm-up of each. Printed: the medians, new/old of the medians and the range of each round's
ratio, the 1-minute load before and after, and the largest difference between the two
cores' outputs of every part. Other processes share the 2 cores: only ratios measured in
the same run mean anything.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import io
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(REPO_ROOT))  # after bench/: nothing of the root shadows its modules
from sphere import grid_arrays, sphere_arrays  # noqa: E402  (bench/ is on the path: this script's folder)

BEFORE = "6c7f14e"  # main before issue 24's speed work (the equation as one accumulator)
SEGMENTS, RINGS, SIZE, GRID = 384, 256, 1024, 1001
PARTS = ("normals", "gouraud", "flat", "gouraud_image", "phong", "fast_phong", "fast_phong_taylor", "store")
SUN = (0.5, 0.3, 0.0)  # scene.py's sun rotation (XYZ Euler), and its camera
CAMERA = (0.0, -4.0, 3.0)


def load_core(ref: str | None):
    """``addon.shading`` of this checkout (``ref`` None) or as git holds it at ``ref``."""
    if ref is None:
        return importlib.import_module("addon.shading")
    folder = Path(tempfile.mkdtemp(prefix="shading-ab-"))
    try:
        data = subprocess.run(["git", "-C", str(REPO_ROOT), "archive", ref, "addon/shading"],
                              check=True, capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        raise SystemExit(f"shading_ab: cannot read addon/shading at {ref!r} from git ({error})") from None
    name = f"core_{ref.replace('-', '_').replace('/', '_')}"
    with tarfile.open(fileobj=io.BytesIO(data)) as archive:
        archive.extractall(folder, filter="data")
    (folder / "addon" / "shading").rename(folder / name)
    sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def sun_axis() -> tuple[float, float, float]:
    """The sun's world +Z for scene.py's XYZ Euler rotation."""
    x, y, z = SUN
    cx, sx, cy, sy, cz, sz = np.cos(x), np.sin(x), np.cos(y), np.sin(y), np.cos(z), np.sin(z)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return tuple(float(v) for v in (rz @ ry @ rx)[:, 2])


class Core:
    """One core's modules and the inputs built with them."""

    def __init__(self, package):
        self.name = package.__name__
        sub = {m: importlib.import_module(f"{package.__name__}.{m}")
               for m in ("mesh", "models", "normals", "illumination", "materials", "raster", "color", "parallel")}
        self.mods = sub
        ill = sub["illumination"]
        self.lighting = ill.Lighting(lights=(ill.Light("SUN", axis=sun_axis()),), viewer=ill.Viewer(position=CAMERA))
        self.materials = sub["materials"].Materials.from_list([sub["materials"].Material()])

    def grid(self):
        positions, corners = grid_arrays(GRID)
        return self.mods["mesh"].MeshArrays(positions.reshape(-1, 3).astype(np.float64), corners,
                                            np.arange(0, len(corners), 4))

    def sphere(self):
        positions, corners, starts, uvs = sphere_arrays(SEGMENTS, RINGS)
        mesh = self.mods["mesh"].MeshArrays(positions.reshape(-1, 3).astype(np.float64), corners, starts)
        sizes = np.diff(np.append(starts, len(corners)))
        quad = sizes == 4
        first = np.stack([starts, starts + 1, starts + 2], axis=1)
        second = np.stack([starts, starts + 2, starts + 3], axis=1)[quad]
        key = np.concatenate([2 * np.arange(len(starts)), 2 * np.flatnonzero(quad) + 1])
        order = np.argsort(key)
        triangles = np.concatenate([first, second])[order]
        faces = np.concatenate([np.arange(len(starts)), np.flatnonzero(quad)])[order]
        return mesh, triangles, faces, uvs.reshape(-1, 2).astype(np.float64)

    def surface(self, mesh, triangles=None, faces=None):
        normals, _ = self.mods["normals"].vertex_normals(mesh, "UNIFORM")
        return self.mods["models"].Surface(mesh, self.materials, self.lighting, vertex_normals=normals,
                                           triangles=triangles, triangle_face=faces)


def timed(work):
    wall, cpu = time.perf_counter(), time.process_time()
    value = work()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def parts_of(core: Core, chunks, sphere, grid, sphere_uv) -> dict:
    """Each part as a function returning (output, {stage: (wall, cpu)})."""
    models = core.mods["models"]

    def normals():
        out, wall, cpu = timed(lambda: core.mods["normals"].vertex_normals(grid, "UNIFORM")[0])
        return out, {"normals": (wall, cpu)}

    grid_surface = core.surface(grid)

    def gouraud():
        out, wall, cpu = timed(lambda: models.gouraud_at_vertices(grid_surface).colors)
        return out, {"shading": (wall, cpu)}

    def image(model_id, hint=True):
        surface = sphere
        fields = getattr(type(sphere), "__dataclass_fields__", {})
        if hint and "samples_per_triangle" in fields:  # what the image target tells the shaders since issue 24
            uv = sphere_uv
            edges = uv[:, 1:] - uv[:, :1]
            texels = 0.5 * np.abs(edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 0, 1] * edges[:, 1, 0]) * SIZE * SIZE
            surface = dataclasses.replace(sphere, samples_per_triangle=texels)

        def run():
            shader, wall, cpu = timed(lambda: models.MODELS[model_id].shader(surface))
            start_w, start_c = time.perf_counter(), time.process_time()
            out = [shader(c.triangle, c.bary) for c in chunks]
            return np.concatenate(out), {"model set-up": (wall, cpu),
                                         "shading": (time.perf_counter() - start_w, time.process_time() - start_c)}
        return run

    phong_colors = np.concatenate([models.PhongShader(sphere)(c.triangle, c.bary) for c in chunks])
    color = core.mods["color"]
    image_mod = None
    try:  # the image target's store, where this core's checkout has it (targets/ needs bpy: copied here)
        image_mod = _store_function(core)
    except Exception:  # noqa: BLE001
        image_mod = None

    def store():
        rgba = np.zeros((SIZE * SIZE, 4), np.float32)
        filled = np.zeros(SIZE * SIZE, bool)
        wall, cpu = time.perf_counter(), time.process_time()
        at = 0
        for c in chunks:
            block = color.opaque_rgba(phong_colors[at:at + len(c)])
            at += len(c)
            image_mod(rgba, c.texel, block)
            filled[c.texel] = True
        return rgba, {"store texels": (time.perf_counter() - wall, time.process_time() - cpu)}

    return {"normals": normals, "gouraud": gouraud, "flat": image("FLAT"), "gouraud_image": image("GOURAUD"),
            "phong": image("PHONG"), "fast_phong": image("FAST_PHONG"),
            "fast_phong_taylor": image("FAST_PHONG", hint=False), "store": store}


def _store_function(core: Core):
    texel = np.dtype((np.void, 16))

    def store_texels(rgba, index, block):
        rgba.view(texel).reshape(-1)[index] = block.view(texel).reshape(-1)
    return store_texels


def load() -> float:
    return os.getloadavg()[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--old", default=BEFORE)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--parts", nargs="*", default=list(PARTS), choices=PARTS)
    parser.add_argument("--size", type=int, default=1024, help="the image parts' size")
    args = parser.parse_args(argv)
    global SIZE
    SIZE = args.size
    cores = {"old": Core(load_core(args.old)), "new": Core(load_core(None))}
    built = {}
    for label, core in cores.items():
        mesh, triangles, faces, uvs = core.sphere()
        sphere = core.surface(mesh, triangles, faces)
        raster = core.mods["raster"].UVRaster(uvs[triangles], SIZE, SIZE)
        chunks = list(raster.chunks())
        built[label] = parts_of(core, chunks, sphere, core.grid(), uvs[triangles])
    results = {label: {part: {} for part in args.parts} for label in cores}
    outputs = {}
    print(f"shading_ab: old {args.old}, new this checkout, images {SIZE}²; load {load():.2f}", flush=True)
    for part in args.parts:
        with cores["new"].mods["parallel"].using(1), cores["old"].mods["parallel"].using(1):
            for label in cores:  # warm-up, and the outputs compared
                outputs[label], _ = built[label][part]()
            for _ in range(args.rounds):
                for label in ("old", "new", "new", "old"):
                    _, stages = built[label][part]()
                    for stage, value in stages.items():
                        results[label][part].setdefault(stage, []).append(value)
        difference = float(np.abs(np.asarray(outputs["new"], np.float64) - np.asarray(outputs["old"], np.float64)).max())
        for stage in results["new"][part]:
            old = results["old"][part][stage]
            new = results["new"][part][stage]
            row = []
            for k, what in ((1, "cpu"), (0, "wall")):
                o = statistics.median(v[k] for v in old)
                n = statistics.median(v[k] for v in new)
                # Each round is old, new, new, old: pair them as (old+old)/(new+new).
                ratios = [(new[2 * r][k] + new[2 * r + 1][k]) / (old[2 * r][k] + old[2 * r + 1][k])
                          for r in range(len(new) // 2)]
                row.append(f"{what} {1e3 * o:7.1f} → {1e3 * n:7.1f} ms  {n / o:5.2f} ({min(ratios):.2f}–{max(ratios):.2f})")
            print(f"{part:>13} {stage:<13} " + "   ".join(row) + f"   max diff {difference:.2g}   load {load():.2f}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
