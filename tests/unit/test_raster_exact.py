"""The UV raster against a brute-force oracle of the spec's contract, sample for sample.

The oracle ("Targets → Image texture"): corners snapped to 1/256 texel, every texel centre
of every triangle's box tested with the three edge functions in Python integers (exact at
any size), a centre on an edge kept by the triangle for which it is a top or left edge,
zero-area triangles skipped. Its samples come in the raster's order — triangle by triangle,
rows bottom to top, columns left to right — which decides the winner where UVs overlap
(the last triangle written). The weights are the raster's stepping, written out: on each
row ``b = (m0·(lo + ½) + m1·(j + ½) + m2) + m0·(i − lo)`` from the row's first covered
column ``lo``, with the affine maps of the unsnapped UVs; they are compared bit for bit, so
a faster raster must give the very numbers the row-by-row one gave (bench/README.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from addon.shading.raster import SUBPIXEL, UVRaster, _barycentric_maps


def raster_stream(uv: np.ndarray, width: int, height: int, **options):
    raster = UVRaster(uv, width, height, **options)
    chunks = list(raster.chunks())
    if not chunks:
        return raster.degenerate, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    return (raster.degenerate, *(np.concatenate([getattr(c, name) for c in chunks]) for name in ("texel", "triangle", "bary")))


def inside(corners: list[tuple[int, int]], px: int, py: int) -> bool:
    """The spec's test in exact integers: left of every edge of the counter-clockwise
    corners, or on an edge that is a top edge (going left) or a left edge (going down)."""
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
        dx, dy = x1 - x0, y1 - y0
        e = dx * (py - y0) - dy * (px - x0)
        top_left = dy < 0 or (dy == 0 and dx < 0)
        if e < 0 or (e == 0 and not top_left):
            return False
    return True


def oracle(uv: np.ndarray, width: int, height: int):
    """(degenerate, texel, triangle, bary) as the contract and the stepping above define them."""
    uv = np.asarray(uv, np.float64)
    x, y = uv[:, :, 0].T * width, uv[:, :, 1].T * height  # (3, T), as the raster scales them
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        m = _barycentric_maps(x, y)
    fx, fy = np.rint(x * SUBPIXEL).astype(np.int64), np.rint(y * SUBPIXEL).astype(np.int64)
    degenerate, texels, triangles, weights = 0, [], [], []
    for t in range(uv.shape[0]):
        corners = [(int(fx[k, t]), int(fy[k, t])) for k in range(3)]
        (x0, y0), (x1, y1), (x2, y2) = corners
        area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if area2 == 0:
            degenerate += 1
            continue
        if area2 < 0:
            corners = [corners[0], corners[2], corners[1]]
        xs, ys = [c[0] for c in corners], [c[1] for c in corners]
        # Every centre 256·k + 128 within the corners' range, clipped to the image.
        columns = range(max(-((SUBPIXEL // 2 - min(xs)) // SUBPIXEL), 0), min((max(xs) - SUBPIXEL // 2) // SUBPIXEL, width - 1) + 1)
        for j in range(max(-((SUBPIXEL // 2 - min(ys)) // SUBPIXEL), 0), min((max(ys) - SUBPIXEL // 2) // SUBPIXEL, height - 1) + 1):
            row = [i for i in columns if inside(corners, SUBPIXEL * i + SUBPIXEL // 2, SUBPIXEL * j + SUBPIXEL // 2)]
            if not row:
                continue
            lo = row[0]
            start1 = m[0][t] * (lo + 0.5) + m[1][t] * (j + 0.5) + m[2][t]
            start2 = m[3][t] * (lo + 0.5) + m[4][t] * (j + 0.5) + m[5][t]
            for i in row:
                b1, b2 = start1 + m[0][t] * float(i - lo), start2 + m[3][t] * float(i - lo)
                texels.append(j * width + i)
                triangles.append(t)
                weights.append((1.0 - b1 - b2, b1, b2))
    return degenerate, np.array(texels, np.int64), np.array(triangles, np.int64), np.array(weights).reshape(-1, 3)


def assert_matches_oracle(uv, width, height, **options):
    degenerate, texel, triangle, bary = raster_stream(np.asarray(uv, np.float64), width, height, **options)
    want_degenerate, want_texel, want_triangle, want_bary = oracle(uv, width, height)
    assert degenerate == want_degenerate
    np.testing.assert_array_equal(texel, want_texel)  # the same texels, in the same order
    np.testing.assert_array_equal(triangle, want_triangle)
    np.testing.assert_array_equal(bary, want_bary)  # bit for bit
    return texel, triangle


def grid(xs, ys, rng: np.random.Generator | None = None, jitter: float = 0.0) -> np.ndarray:
    """The grid of vertices ``xs × ys`` triangulated along alternating diagonals, inner
    vertices jittered by up to ``jitter`` of the spacing (none without ``rng``)."""
    gx, gy = np.meshgrid(np.asarray(xs, float), np.asarray(ys, float))
    if rng is not None:
        inner = np.zeros(gx.shape, bool)
        inner[1:-1, 1:-1] = True
        gx = gx + inner * rng.uniform(-jitter, jitter, gx.shape) * np.diff(xs).min()
        gy = gy + inner * rng.uniform(-jitter, jitter, gy.shape) * np.diff(ys).min()
    points, n, tris = np.stack([gx.ravel(), gy.ravel()], 1), len(xs), []
    for j in range(len(ys) - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            tris += [(a, b, c), (a, c, d)] if (i + j) % 2 else [(a, b, d), (b, c, d)]
    return points[np.array(tris)]


def unit_grid(n: int, rng: np.random.Generator) -> np.ndarray:
    return grid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), rng, 0.3)


def test_shared_edges_of_a_jittered_mesh_each_texel_once_in_order():
    uv = unit_grid(9, np.random.default_rng(3))
    texel, _ = assert_matches_oracle(uv, 37, 29)
    np.testing.assert_array_equal(np.bincount(texel, minlength=37 * 29), 1)


def test_vertices_and_edges_exactly_on_texel_centres():
    # Every vertex a texel centre: edges along rows and columns of centres (flat and vertical
    # edges on both sides of a triangle) and through centres on the diagonals.
    w, h = 12, 10
    on_centres = grid((np.array([0, 3, 6, 9, 11]) + 0.5) / w, (np.array([0, 3, 4, 9]) + 0.5) / h)
    square = [[(0.5 / w, 0.5 / h), (6.5 / w, 0.5 / h), (0.5 / w, 6.5 / h)], [(6.5 / w, 0.5 / h), (6.5 / w, 6.5 / h), (0.5 / w, 6.5 / h)]]
    texel, _ = assert_matches_oracle(np.concatenate([on_centres, np.array(square)]), w, h)
    assert len(texel)


def test_slivers_needles_and_snapped_flips():
    p = (10 / 19, 10 / 19 + 1e-9)  # snaps across the diagonal (test_properties' sliver)
    uv = np.array([
        [(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), p], [(1, 1), (0, 1), p], [(0, 1), (0, 0), p],
        [(0.01, 0.5), (0.99, 0.5 + 1e-7), (0.5, 0.5 + 2e-7)],  # thinner than the snap
        [(0.0, 0.31), (1.0, 0.33), (0.0, 0.3101)],  # a needle across the image
        [(0.2, 0.0), (0.2005, 1.0), (0.2001, 0.0)],  # a vertical needle
    ])
    for size in ((1, 3), (17, 13), (64, 64)):
        assert_matches_oracle(uv, *size)


def test_huge_tiny_clockwise_and_overlapping_triangles():
    rng = np.random.default_rng(11)
    tiny = rng.uniform(0.0, 1.0, (60, 1, 2)) + rng.normal(scale=0.004, size=(60, 3, 2))  # under a texel
    huge = np.array([[(-30.0, -20.0), (45.0, -10.0), (-5.0, 60.0)],  # the whole image many times over
                     [(0.9, 0.1), (0.1, 0.1), (0.5, 0.95)]])  # clockwise, over the tiny ones
    uv = np.concatenate([tiny, huge, tiny[::7, ::-1]])  # overlaps, and clockwise copies
    texel, triangle = assert_matches_oracle(uv, 48, 40)
    assert np.count_nonzero(triangle == len(tiny)) == 48 * 40


def test_udim_offset_uvs_as_the_image_target_shifts_them():
    # Tiles 1002 and 1013 (u 1–2; u 2–3, v 1–2): their UVs minus the tile's corner, as
    # targets/image.py hands them over, rounding included; neighbours outside are clipped.
    rng = np.random.default_rng(5)
    base = unit_grid(6, rng)
    for offset in ((1.0, 0.0), (2.0, 1.0)):
        uv = np.concatenate([base + offset, base + (offset[0] + 1, offset[1])])
        assert_matches_oracle(uv - np.asarray(offset), 32, 24)


def test_all_uvs_at_one_point_cover_nothing():
    uv = np.full((50, 3, 2), 0.37)
    degenerate, texel, _, _ = raster_stream(uv, 16, 16)
    assert degenerate == 50 and len(texel) == 0
    assert UVRaster(uv, 16, 16).blocks() == []


@pytest.mark.parametrize("candidates", [1, 7, 50, 1000])
def test_any_chunking_gives_the_same_stream(candidates):
    rng = np.random.default_rng(candidates)
    uv = np.concatenate([unit_grid(5, rng), rng.uniform(-0.1, 1.1, (40, 1, 2)) + rng.normal(scale=0.05, size=(40, 3, 2))])
    assert_matches_oracle(uv, 31, 27, candidates=candidates)
