"""Texel boxes, the method issue #24 asked to measure, against the add-on's UV raster.

    .venv/bin/python bench/raster_boxes.py [--rounds N]

Not used by the add-on: kept so the figures in bench/README.md ("Why the speed targets are
missed", the raster) can be measured again. On the bench sphere's UVs at 1024² (every box
at most 4 rows × 4 columns there: 4 × 3 on this sphere) a triangle's 16 box centres are
tested with its three integer edge functions at once, channel-major (rows, columns,
triangles, so each compare runs over triangles), packed into a 16-bit coverage code per
triangle, and the texels read out of the codes through lookup tables (set bits in order,
the first set bit of each row) — no rows, no spans, no division. The weights are the
raster's own stepping along each row (``b = start(lo) + m·(i − lo)``), so the samples are
the raster's bit for bit, and the run stops if they are not. The set-up (snapping, edge
functions, barycentric maps, boxes) is the raster's own helpers, in one pass.

Printed: medians over rounds (box, raster, raster, box each round, after a warm-up), CPU
seconds of this process on one thread, and the 1-minute load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(REPO_ROOT))  # after bench/: nothing of the root shadows its modules
from sphere import sphere_uv_triangles  # noqa: E402  (bench/ is on the path: this script's folder)

from addon.shading import parallel, raster  # noqa: E402

SIZE, BOX = 1024, 4  # at most BOX rows and columns a box
TRIANGLES = 1 << 14  # triangles a block
_bits = (np.arange(1 << 16)[:, None] >> np.arange(16)) & 1
POPCOUNT = _bits.sum(axis=1)
NTH_BIT = np.argsort(1 - _bits, axis=1, kind="stable").ravel()  # code·16 + k: the k-th set bit of code
FIRST_BIT = np.array([(n & -n).bit_length() - 1 if n else 0 for n in range(1 << BOX)])  # of a row's BOX bits
del _bits


def set_up(uv: np.ndarray, width: int, height: int) -> dict:
    x, y = uv[:, :, 0].T * width, uv[:, :, 1].T * height
    fx, fy = np.rint(x * raster.SUBPIXEL).astype(np.int64), np.rint(y * raster.SUBPIXEL).astype(np.int64)
    area2 = (fx[1] - fx[0]) * (fy[2] - fy[0]) - (fy[1] - fy[0]) * (fx[2] - fx[0])
    clockwise = area2 < 0
    for f in (fx, fy):
        f[1], f[2] = np.where(clockwise, f[2], f[1]), np.where(clockwise, f[1], f[2])
    a, b, c, bias = raster._edge_functions(fx, fy)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        affine = np.array(raster._barycentric_maps(x, y))
    column_lo, column_hi = raster._centre_range(fx, width)
    row_lo, row_hi = raster._centre_range(fy, height)
    has = (area2 != 0) & (column_hi >= column_lo) & (row_hi >= row_lo)
    columns, rows = np.where(has, column_hi - column_lo + 1, 0), np.where(has, row_hi - row_lo + 1, 0)
    if max(columns.max(), rows.max()) > BOX:
        raise SystemExit(f"raster_boxes: a box exceeds {BOX}×{BOX} texels at {width}×{height}")
    half = raster.SUBPIXEL // 2
    at_corner = a * (column_lo * raster.SUBPIXEL + half) + b * (row_lo * raster.SUBPIXEL + half) + c - bias  # (3, T)
    return {"a": a * raster.SUBPIXEL, "b": b * raster.SUBPIXEL, "at_corner": at_corner, "affine": affine,
            "column_lo": column_lo, "row_lo": row_lo, "columns": columns, "rows": rows, "width": width}


def box_block(s: dict, first: int, stop: int):
    """Texel, triangle and weights of triangles ``first`` to ``stop``, in the raster's order."""
    part, n = slice(first, stop), stop - first
    k = np.arange(BOX)[:, None]
    covered = None
    for e in range(3):
        row = s["at_corner"][e, part] + s["b"][e, part] * k  # (rows, t)
        column = -s["a"][e, part] * k  # (columns, t)
        if e == 0:  # outside the box: never covered
            row = np.where(k < s["rows"][part], row, np.iinfo(np.int64).min)
            column = np.where(k < s["columns"][part], column, np.iinfo(np.int64).max)
        inside = row[:, None, :] >= column[None, :, :]  # (rows, columns, t)
        covered = inside if covered is None else np.logical_and(covered, inside, out=covered)
    code = np.zeros(n, np.int64)
    for bit, plane in enumerate(covered.reshape(BOX * BOX, n)):
        code |= plane.astype(np.int64) << bit
    count = np.take(POPCOUNT, code)
    local = np.repeat(np.arange(n), count)
    rank = np.arange(len(local)) - np.take(np.cumsum(count) - count, local)
    texel_code = np.take(code, local)
    bit = np.take(NTH_BIT, texel_code * 16 + rank)
    j_box, i_box = bit // BOX, bit % BOX
    lo = np.take(FIRST_BIT, (texel_code >> (BOX * j_box)) & (1 << BOX) - 1)  # the row's first covered column
    triangle = local + first
    column0 = np.take(s["column_lo"], triangle)
    j = np.take(s["row_lo"], triangle) + j_box
    m = [np.take(values, triangle) for values in s["affine"]]
    x0, y, steps = (column0 + lo) + 0.5, j + 0.5, (i_box - lo).astype(np.float64)
    weights = np.empty((3, len(local)))
    np.add(m[0] * x0 + m[1] * y + m[2], m[0] * steps, out=weights[1])
    np.add(m[3] * x0 + m[4] * y + m[5], m[3] * steps, out=weights[2])
    np.subtract(1.0 - weights[1], weights[2], out=weights[0])
    return j * s["width"] + column0 + i_box, triangle, weights.T


def boxes(uv: np.ndarray) -> list:
    s = set_up(uv, SIZE, SIZE)
    return [box_block(s, first, min(first + TRIANGLES, len(uv))) for first in range(0, len(uv), TRIANGLES)]


def spans(uv: np.ndarray) -> list:
    r = raster.UVRaster(uv, SIZE, SIZE)
    return [(c.texel, c.triangle, c.bary) for block in r.blocks() for c in r.block_samples(block)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    uv = sphere_uv_triangles(384, 256)
    with parallel.using(1):
        got, want = ([np.concatenate([p[k] for p in f(uv)]) for k in range(3)] for f in (boxes, spans))
        if not all(np.array_equal(g, w) for g, w in zip(got, want, strict=True)):
            raise SystemExit("raster_boxes: the boxes' samples differ from the raster's")
        del got, want
        load = os.getloadavg()[0]
        runs = {"boxes": [], "raster": []}
        for name in ("boxes", "raster"):  # warm-up
            (boxes if name == "boxes" else spans)(uv)
        for _ in range(max(args.rounds, 1)):
            for name in ("boxes", "raster", "raster", "boxes"):
                cpu = time.process_time()
                (boxes if name == "boxes" else spans)(uv)
                runs[name].append(time.process_time() - cpu)
    medians = {name: statistics.median(values) for name, values in runs.items()}
    print(f"{SIZE}², bench sphere, one thread, CPU ms (set-up included), {args.rounds} rounds, identical samples; "
          f"load {load:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(f"  texel boxes {1e3 * medians['boxes']:.0f}, raster {1e3 * medians['raster']:.0f}, "
          f"boxes/raster {medians['boxes'] / medians['raster']:.2f} "
          f"(runs {min(runs['boxes']) * 1e3:.0f}–{max(runs['boxes']) * 1e3:.0f} and "
          f"{min(runs['raster']) * 1e3:.0f}–{max(runs['raster']) * 1e3:.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
