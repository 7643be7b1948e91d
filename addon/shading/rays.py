"""Shadow and occlusion rays, cast a family at a time: pure numpy, float64.

docs/theory.md, "Shadows and ambient occlusion". A sample ``o`` is *blocked* toward a light
when the segment from it toward the light — ``o + t·L`` for ``t`` in ``(ε, ∞)`` for a sun,
``(ε, t_max)`` for one direction of ambient occlusion, ``(ε, d − ε)`` to a point, spot or
area light at distance ``d`` — meets a triangle of the occluders. ``ε`` (:func:`offset`)
keeps a sample from being blocked by the triangles it lies on (shadow acne) while no wall
thicker than it lets light through (docs/theory.md has the figures).

Every ray of a *family* shares its direction (:class:`Parallel`: a sun, one direction of
ambient occlusion) or its end (:class:`Converging`: a point, spot or area light), so the
rays and the triangles can be projected together onto one plane (for a point light, the
six faces of a cube about it): a ray can only meet a triangle whose projected bounding box
holds the ray's projected point. The samples are sorted into a grid of cells on that plane
and each triangle's box is expanded into the runs of samples in the cells it covers, one
run per row of cells; the candidate pairs are then tested, all at once, against the
triangle's plane (where along the ray the plane is met), and those that meet the plane
within the window against the triangle itself: the barycentric coordinates of the ray's
projected point in the triangle's projection (exact, as the projection follows the rays),
or in 3D for a triangle seen edge-on or cut by a cube face's plane. Nothing loops over rays
or triangles in Python; a family's projected triangles are set up once and serve every
chunk of samples, from any thread (nothing is written after set-up). Against Blender's own
ray caster (Geometry Nodes' Raycast node; bench/shadows.py): the same hits, and no BVH to
build for every bake.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import parallel
from .mesh import FloatArray, IntArray

# ε = OFFSET × the scene's size (the occluders' and samples' largest coordinate or extent):
# the float64 rounding of a meeting point on the sample's own triangles is ~1e-16 of it,
# 1e-13 for a triangle at a grazing angle of 0.06°; walls thinner than ε let light through.
OFFSET = 1e-7
# A point inside a triangle when its barycentric coordinates are ≥ −TOUCH: rays through a
# shared edge meet both triangles, so no ray slips between two.
TOUCH = 1e-9
# Cells of the sample grid are a typical projected box's side / CELL wide.
CELL = 3.0


def offset(occluders: Occluders, origins: FloatArray) -> float:
    """``ε`` for rays from ``origins`` among ``occluders``: OFFSET × the scene's size."""
    size = occluders.scale
    if len(origins):
        size = max(size, float(np.abs(origins).max()))
    return OFFSET * max(size, 1.0e-30)


@dataclass(frozen=True, eq=False)
class Occluders:
    """Triangles that block rays, in world space: ``points`` (V, 3) and ``corners`` (T, 3)
    vertex indices of each triangle."""

    points: FloatArray
    corners: IntArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", np.ascontiguousarray(self.points, np.float64).reshape(-1, 3))
        object.__setattr__(self, "corners", np.ascontiguousarray(self.corners, np.int64).reshape(-1, 3))

    def __len__(self) -> int:
        return len(self.corners)

    @cached_property
    def columns(self) -> FloatArray:
        """(3, V) the points channel-major."""
        return np.ascontiguousarray(self.points.T)

    @cached_property
    def corner_columns(self) -> IntArray:
        """(3, T) the corners, one row per corner of the triangles."""
        return np.ascontiguousarray(self.corners.T)

    def corner(self, k: int, triangle: IntArray | None = None) -> FloatArray:
        """(3, K) corner ``k`` of ``triangle`` (all of them by default), channel-major."""
        index = self.corner_columns[k] if triangle is None else np.take(self.corner_columns[k], triangle)
        return np.take(self.columns, index, axis=1)

    @cached_property
    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """(3, T) each: the least and the greatest coordinate of each triangle's corners."""
        corners = [self.corner(k) for k in range(3)]
        return (np.minimum(np.minimum(corners[0], corners[1]), corners[2]),
                np.maximum(np.maximum(corners[0], corners[1]), corners[2]))

    @cached_property
    def planes(self) -> FloatArray:
        """(4, T): each triangle's plane ``n·x = c`` with ``n = (b − a)×(c − a)`` (not unit)."""
        a = self.corner(0)
        e1, e2 = self.corner(1) - a, self.corner(2) - a
        out = np.empty((4, len(self)))
        out[0] = e1[1] * e2[2] - e1[2] * e2[1]
        out[1] = e1[2] * e2[0] - e1[0] * e2[2]
        out[2] = e1[0] * e2[1] - e1[1] * e2[0]
        out[3] = out[0] * a[0] + out[1] * a[1] + out[2] * a[2]
        return out

    @cached_property
    def scale(self) -> float:
        """The largest coordinate of any corner: the size rounding is relative to."""
        return float(np.abs(self.points).max()) if len(self.points) else 0.0

    def select(self, triangles: np.ndarray) -> Occluders:
        """The occluders made of the chosen triangles (a bool mask or indices)."""
        return Occluders(self.points, self.corners[triangles])

    def inside(self, triangle: IntArray, point: FloatArray) -> np.ndarray:
        """Whether each (3, K) ``point`` (on its triangle's plane) lies in ``triangle`` (K,)."""
        a = self.corner(0, triangle)
        e1 = self.corner(1, triangle) - a
        e2 = self.corner(2, triangle) - a
        w = point - a
        d11, d12, d22 = (e1 * e1).sum(0), (e1 * e2).sum(0), (e2 * e2).sum(0)
        w1, w2 = (w * e1).sum(0), (w * e2).sum(0)
        area = d11 * d22 - d12 * d12
        u = d22 * w1 - d12 * w2
        v = d11 * w2 - d12 * w1
        slack = TOUCH * area
        return (area > 0.0) & (u >= -slack) & (v >= -slack) & (u + v <= area + slack)


# Samples of a family's rays cast together: at least PART a band when they are cast on
# several threads, at most BAND (the candidate pairs, ~10 a sample at ~50 bytes each, stay
# ~32 MiB a band). Each band is a strip of the projected plane, so each finds its own
# triangles there (no triangle is expanded twice but those a band's edge cuts).
PART = 1 << 15
BAND = 1 << 16
PAIR_BYTES = 300  # candidate pairs' arrays per sample of a band at their peak (bytes), for memory estimates


def in_bands(work, coordinate: FloatArray, count: int) -> np.ndarray:
    """``work(indices)`` (→ bool per index) over ``count`` samples cut into bands of their
    projected ``coordinate``, one band per thread (shading.parallel) and at most BAND
    samples a band, joined; all at once for few samples on one thread."""
    threads = 1 if parallel.serial() else min(parallel.worker_count(), count // PART)
    bands = max(threads, -(-count // BAND))
    if bands <= 1:
        return work(np.arange(count))
    low, high = coordinate.min(), coordinate.max()
    key = ((coordinate - low) * (65535.0 / max(high - low, 1e-300))).astype(np.uint16)
    parts = np.array_split(np.argsort(key, kind="stable"), bands)
    out = np.zeros(count, bool)
    for part, result in zip(parts, parallel.ordered(work, parts), strict=True):
        out[part] = result
    return out


def frame(direction: FloatArray) -> FloatArray:
    """(3, 3) rows ``u, v, d``: an orthonormal frame whose third axis is the unit ``direction``."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(d, u), d])


@dataclass(frozen=True, eq=False)
class Boxes:
    """Triangles projected onto a plane: ``triangle`` (K,) their indices, ``low``/``high``
    (2, K) their projected bounding boxes, ``median`` a typical box's larger side."""

    triangle: IntArray
    low: FloatArray
    high: FloatArray
    # (6, K) each triangle's barycentric coordinates as affine functions of the projected
    # point (affine_coordinates), NaN for one clipped by a cube face's plane (not a triangle there)
    affine: FloatArray | None = None

    def pick(self, keep: np.ndarray) -> Boxes:
        """The boxes of the triangles ``keep`` (a mask) selects."""
        return Boxes(self.triangle[keep], self.low[:, keep], self.high[:, keep],
                     None if self.affine is None else self.affine[:, keep])

    @cached_property
    def median(self) -> float:
        if not len(self.triangle):
            return 0.0
        side = np.maximum(self.high[0] - self.low[0], self.high[1] - self.low[1])
        step = max(len(side) // 4096, 1)  # a typical size: a few thousand boxes tell it
        return float(np.median(side[::step]))


def lowest(values: FloatArray) -> FloatArray:
    """The least of the three rows of (3, K) ``values`` (a chain of minimums: 9× faster
    than ``min(axis=0)`` over a short axis)."""
    return np.minimum(np.minimum(values[0], values[1]), values[2])


def highest(values: FloatArray) -> FloatArray:
    return np.maximum(np.maximum(values[0], values[1]), values[2])


# A triangle seen within this cosine of edge-on has its projection's coordinates computed
# with too little precision (they grow as 1/cos): its pairs take the 3D test instead.
EDGE_ON = 1e-6


def affine_coordinates(x: FloatArray, y: FloatArray, area: FloatArray) -> FloatArray:
    """(6, T) ``a1, b1, c1, a2, b2, c2``: a projected point ``(X, Y)`` has the barycentric
    coordinates ``λ1 = a1·X + b1·Y + c1``, ``λ2 = a2·X + b2·Y + c2`` (of corners 1 and 2) in
    the triangle whose corners project to ``x``, ``y`` ((3, T), a row per corner); NaN for a
    triangle whose projected area is under EDGE_ON of ``area`` (twice its area in 3D)."""
    dx1, dy1, dx2, dy2 = x[1] - x[0], y[1] - y[0], x[2] - x[0], y[2] - y[0]
    projected = dx1 * dy2 - dx2 * dy1
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = np.where(np.abs(projected) > EDGE_ON * area, 1.0 / projected, np.nan)
    out = np.empty((6, x.shape[1]))
    out[0], out[1] = dy2 * inverse, -dx2 * inverse
    out[3], out[4] = -dy1 * inverse, dx1 * inverse
    out[2] = -(out[0] * x[0] + out[1] * y[0])
    out[5] = -(out[3] * x[0] + out[4] * y[0])
    return out


def inside_projected(affine: FloatArray, triangle: IntArray, px: FloatArray, py: FloatArray) -> np.ndarray:
    """Whether each projected point (``px``, ``py``) lies in its ``triangle``'s projection
    (``affine``: :func:`affine_coordinates`), on its edges included (``TOUCH``)."""
    one = np.take(affine[0], triangle) * px
    one += np.take(affine[1], triangle) * py
    one += np.take(affine[2], triangle)
    two = np.take(affine[3], triangle) * px
    two += np.take(affine[4], triangle) * py
    two += np.take(affine[5], triangle)
    return (one >= -TOUCH) & (two >= -TOUCH) & (one + two <= 1.0 + TOUCH)


def projected_boxes(x: FloatArray, y: FloatArray, area: FloatArray, keep: np.ndarray | None = None) -> Boxes:
    """:class:`Boxes` (with the affine coordinates) of triangles whose corners project to
    ``x``, ``y`` ((3, T) each, a row per corner), of twice the 3D ``area``; ``keep``: a mask
    of the triangles to keep."""
    low, high = np.stack([lowest(x), lowest(y)]), np.stack([highest(x), highest(y)])
    boxes = Boxes(np.arange(x.shape[1]), low, high, affine_coordinates(x, y, area))
    return boxes if keep is None or keep.all() else boxes.pick(keep)


def hits(occluders: Occluders, boxes: Boxes, triangle: IntArray, px: FloatArray, py: FloatArray,
         point: callable) -> np.ndarray:
    """Which pairs (``triangle``: indices into ``boxes``; the rays' projected points ``px``,
    ``py``) meet their triangle: by its projection where that is well conditioned, else in
    3D at the plane's meeting ``point(pairs)`` ((3, K) of the pairs' indices)."""
    exact = np.isnan(np.take(boxes.affine[0], triangle))
    if not exact.any():
        return inside_projected(boxes.affine, triangle, px, py)
    out = np.zeros(len(triangle), bool)
    flat = np.flatnonzero(~exact)
    out[flat] = inside_projected(boxes.affine, triangle[flat], px[flat], py[flat])
    steep = np.flatnonzero(exact)
    out[steep] = occluders.inside(boxes.triangle[triangle[steep]], point(steep))
    return out


def runs(start: IntArray, count: IntArray) -> IntArray:
    """``concatenate([arange(s, s + n) for s, n in zip(start, count)])`` for counts > 0: steps
    of 1, and at each run's start the jump from the last run's end, added up (a cumulative
    sum is half the cost of repeating each run's offset)."""
    total = int(count.sum())
    if not total:
        return np.zeros(0, np.int64)
    step = np.ones(total, np.int64)
    first = np.cumsum(count)
    first -= count
    step[first[1:]] = start[1:] - start[:-1] - count[:-1] + 1
    step[0] = start[0]
    return np.cumsum(step, out=step)


def sort_order(key: IntArray) -> IntArray:
    """A stable argsort of non-negative int64 ``key`` below 2³²: two 16-bit radix passes
    (numpy sorts 16-bit integers by radix: 7 ms for 100k keys against 24 for one argsort)."""
    low = np.argsort((key & 0xFFFF).astype(np.uint16), kind="stable")
    if int(key.max(initial=0)) < 1 << 16:
        return low
    return low[np.argsort((key[low] >> 16).astype(np.uint16), kind="stable")]


# Candidate pairs are tested GROUP at a time: the dozen arrays a group's tests make then stay
# in the 1 MiB L2 cache (a band's ~10 pairs a sample at once spilled to memory: 2× the time).
GROUP = 1 << 15


@dataclass(frozen=True, eq=False)
class Candidates:
    """The (triangle, sample) pairs a family tests, as runs: run ``i`` pairs triangle
    ``triangle[i]`` (an index into the boxes) with the samples in places ``first[i]`` …
    ``first[i] + count[i] − 1`` of ``order`` (the samples sorted by cell, so that a run reads
    consecutive samples)."""

    triangle: IntArray
    first: IntArray
    count: IntArray
    order: IntArray

    def groups(self):
        """The pairs, :data:`GROUP` or so at a time (whole runs): ``(triangle, slot)`` per
        pair, ``slot`` the sample's place in ``order``."""
        if not len(self.count):
            return
        ends = np.cumsum(self.count)
        cuts = np.searchsorted(ends, np.arange(GROUP, int(ends[-1]), GROUP), side="left") + 1
        bounds = np.unique(np.concatenate([[0], cuts[cuts < len(ends)], [len(ends)]]))
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            count = self.count[a:b]
            yield np.repeat(self.triangle[a:b], count), runs(self.first[a:b], count)


def typical_side(boxes: Boxes, within: IntArray | None = None) -> float:
    """:attr:`Boxes.median` of the boxes ``within`` selects (all of them by default), without
    picking them out."""
    if within is None:
        return boxes.median
    if not len(within):
        return 0.0
    some = within[:: max(len(within) // 4096, 1)]
    low, high = boxes.low[:, some], boxes.high[:, some]
    return float(np.median(np.maximum(high[0] - low[0], high[1] - low[1])))


def candidates(sx: FloatArray, sy: FloatArray, boxes: Boxes, window: np.ndarray | None = None) -> Candidates:
    """The (triangle, sample) pairs whose projected box holds the sample's projected point
    (``sx``, ``sy``), among the boxes ``window`` (a mask) keeps, all by default. The samples
    are sorted into a grid of cells about a third of a typical box wide (at most four a
    sample), and each box becomes one run of samples per row of cells it covers: a superset
    of the pairs, a cell's width wider at most."""
    n = len(sx)
    empty = np.zeros(0, np.int64)
    if not n or not len(boxes.triangle):
        return Candidates(empty, empty, empty, empty)
    x0, x1, y0, y1 = sx.min(), sx.max(), sy.min(), sy.max()
    low, high = boxes.low, boxes.high
    inside = (high[0] >= x0) & (low[0] <= x1) & (high[1] >= y0) & (low[1] <= y1)
    within = None
    if window is not None:
        within = np.flatnonzero(window)
        inside &= window
    picked = np.flatnonzero(inside)
    if not len(picked):
        return Candidates(empty, empty, empty, empty)
    width, height = max(x1 - x0, 1e-300), max(y1 - y0, 1e-300)
    side = typical_side(boxes, within)
    cell = max(side / CELL, np.sqrt(width * height / (4.0 * n)), max(width, height) / 8192.0)
    columns, rows = int(width / cell) + 1, int(height / cell) + 1
    inverse = 1.0 / cell
    key = np.minimum(((sy - y0) * inverse).astype(np.int64), rows - 1) * columns
    key += np.minimum(((sx - x0) * inverse).astype(np.int64), columns - 1)
    order = sort_order(key)
    starts = np.zeros(columns * rows + 1, np.int64)
    np.cumsum(np.bincount(key, minlength=columns * rows), out=starts[1:])
    if len(picked) < len(boxes.triangle):
        low, high = low[:, picked], high[:, picked]
    c0 = np.clip(((low[0] - x0) * inverse).astype(np.int64), 0, columns - 1)
    c1 = np.clip(((high[0] - x0) * inverse).astype(np.int64), 0, columns - 1)
    r0 = np.clip(((low[1] - y0) * inverse).astype(np.int64), 0, rows - 1)
    r1 = np.clip(((high[1] - y0) * inverse).astype(np.int64), 0, rows - 1)
    spans = r1 - r0 + 1
    # One entry per row of cells of each box: its row is its rank among the box's entries + r0.
    entry = np.repeat(np.arange(len(picked)), spans)
    cells = np.arange(len(entry), dtype=np.int64)
    cells -= np.repeat(np.cumsum(spans) - spans - r0, spans)
    cells *= columns
    first = starts[cells + c0[entry]]
    count = starts[cells + c1[entry] + 1] - first
    full = np.flatnonzero(count)
    return Candidates(picked[entry[full]], first[full], count[full], order)


@dataclass(frozen=True, eq=False)
class Parallel:
    """Rays ``o + t·d`` for ``t`` in ``(ε, t_max)``: a sun (``t_max`` ∞) or one direction of
    ambient occlusion (``t_max`` its distance). The triangles are projected along ``d``
    once, at construction: in the frame ``u, v, d`` a sample is ``(x, y, z)`` and a triangle's
    plane is met at ``t = r − p·x − q·y − z``."""

    occluders: Occluders
    direction: FloatArray
    t_max: float = np.inf

    def __post_init__(self) -> None:
        rows = frame(self.direction)
        object.__setattr__(self, "direction", rows[2])
        occ = self.occluders
        projected = rows @ occ.columns  # (3, V) in the frame
        corners = occ.corner_columns
        x, y, z = (np.take(projected[k], corners) for k in range(3))  # (3, T): a row per corner
        normal = rows @ occ.planes[:3]  # (3, T) in the frame; n·d is its third row
        facing = normal[2]
        area = np.sqrt((normal * normal).sum(axis=0))
        boxes = projected_boxes(x, y, area, facing != 0.0)  # a triangle edge-on to the rays is never met
        depth = (lowest(z), highest(z))
        plane = np.stack([normal[0], normal[1], occ.planes[3]])
        if len(boxes.triangle) < len(occ):
            depth = (depth[0][boxes.triangle], depth[1][boxes.triangle])
            plane, facing = plane[:, boxes.triangle], facing[boxes.triangle]
        plane /= facing
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_boxes", boxes)
        object.__setattr__(self, "_depth", depth)
        object.__setattr__(self, "_plane", plane)

    def blocked(self, origins: FloatArray, epsilon: float, backward: np.ndarray | None = None) -> np.ndarray:
        """(N,) True where the ray from each of the (N, 3) ``origins`` meets a triangle;
        ``backward`` (N,) bool: those samples' rays go along −d instead (t in (−t_max, −ε)).
        The rays along d and −d project to the same point, so one family casts both (the
        antipodal directions of ambient occlusion)."""
        origins = np.asarray(origins, np.float64).reshape(-1, 3)
        out = np.zeros(len(origins), bool)
        if not len(origins) or not len(self._boxes.triangle):
            return out
        local = self._rows @ origins.T  # (3, N) in the frame

        def part(indices):
            return self._blocked(origins[indices], local[:, indices], epsilon,
                                 None if backward is None else backward[indices])

        return in_bands(part, local[0], len(origins))

    def _blocked(self, origins: FloatArray, local: FloatArray, epsilon: float, backward: np.ndarray | None) -> np.ndarray:
        out = np.zeros(len(origins), bool)
        low, high = self._depth
        if backward is not None and not backward.any():
            backward = None
        if backward is None:  # a triangle blocks only the samples below it along d, within t_max
            window = (high > local[2].min() + epsilon) & (low < local[2].max() + self.t_max)
        else:
            window = (high > local[2].min() - self.t_max) & (low < local[2].max() + self.t_max)
        pairs = candidates(local[0], local[1], self._boxes, None if window.all() else window)
        if not len(pairs.triangle):
            return out
        x, y, z = np.take(local, pairs.order, axis=1)  # sorted by cell: runs of pairs read in order
        behind = None if backward is None else backward[pairs.order]
        for triangle, slot in pairs.groups():
            self._test(triangle, slot, x, y, z, behind, epsilon, pairs.order, origins, out)
        return out

    def _test(self, triangle: IntArray, slot: IntArray, x: FloatArray, y: FloatArray, z: FloatArray,
              behind: np.ndarray | None, epsilon: float, order: IntArray, origins: FloatArray, out: np.ndarray) -> None:
        """Test the pairs of ``triangle`` (into the boxes) and the sample in ``slot`` of
        ``order`` (``x``, ``y``, ``z``: the samples in that order; ``behind``: theirs cast along
        −d); set ``out`` where a pair meets."""
        plane = self._plane
        px, py = np.take(x, slot), np.take(y, slot)
        t = np.take(plane[2], triangle)
        t -= np.take(plane[0], triangle) * px
        t -= np.take(plane[1], triangle) * py
        t -= np.take(z, slot)
        if behind is None:
            meets = np.flatnonzero((t > epsilon) & (t < self.t_max))
        else:
            back = np.take(behind, slot)
            meets = np.flatnonzero(np.where(back, (t < -epsilon) & (t > -self.t_max), (t > epsilon) & (t < self.t_max)))
        if not len(meets):
            return
        # The projection along d is exact: the ray meets the triangle where its point lies in
        # the triangle's projection.
        sample = order[slot[meets]]

        def point(pick):
            return origins[sample[pick]].T + t[meets[pick]] * self.direction[:, None]

        out[sample[hits(self.occluders, self._boxes, triangle[meets], px[meets], py[meets], point)]] = True


# The six faces of a cube about a point light: rows u, v, a (a the face's axis).
_FACES = []
for _axis in range(3):
    for _sign in (1.0, -1.0):
        _a = np.zeros(3)
        _a[_axis] = _sign
        _u = np.zeros(3)
        _u[(_axis + 1) % 3] = 1.0
        _FACES.append(np.stack([_u, np.cross(_a, _u), _a]))
CUBE_FACES = tuple(_FACES)


def face_boxes(corners: list[FloatArray], normals: FloatArray, face: FloatArray) -> Boxes:
    """:class:`Boxes` on one cube face (coordinates ``(q·u/q·a, q·v/q·a)`` in [−1, 1]²) of
    triangles whose three corners are ``corners`` ((3, T) each, from the light), of
    (unnormalised) ``normals`` (3, T). A triangle with corners behind the face's plane
    (``q·a ≤ 0``) is clipped there: where an edge crosses the plane its projection runs off
    to infinity, toward the signs of the crossing point's ``u`` and ``v``, so the box is
    opened that way (a conservative box), and its pairs take the 3D test (its affine
    coordinates are NaN); one wholly behind is left out."""
    along = np.stack([face[2] @ q for q in corners])  # (3, T)
    front = along > 0.0
    near = np.flatnonzero(front[0] | front[1] | front[2])
    if len(near) < along.shape[1]:
        along, front = along[:, near], front[:, near]
        corners = [q[:, near] for q in corners]
    safe = np.where(front, along, 1.0)
    low, high = np.empty((2, len(near))), np.empty((2, len(near)))
    projected = []
    for k in range(2):
        coordinate = np.stack([face[k] @ q for q in corners]) / safe
        projected.append(coordinate)
        low[k] = lowest(np.where(front, coordinate, np.inf))
        high[k] = highest(np.where(front, coordinate, -np.inf))
    affine = affine_coordinates(projected[0], projected[1], np.zeros(len(near)))
    normal = normals[:, near] if len(near) < normals.shape[1] else normals
    seen = np.abs((normal * corners[0]).sum(axis=0))  # |n·q|: the cosine seen from the light, times |n||q|
    sizes = np.sqrt((normal * normal).sum(axis=0) * (corners[0] * corners[0]).sum(axis=0))
    affine[:, ~(front[0] & front[1] & front[2]) | (seen <= EDGE_ON * sizes)] = np.nan
    mixed = np.flatnonzero(~(front[0] & front[1] & front[2]))
    for i, j in ((0, 1), (1, 2), (2, 0)) if len(mixed) else ():
        crossing = mixed[front[i, mixed] != front[j, mixed]]
        if not len(crossing):
            continue
        ai, aj = along[i, crossing], along[j, crossing]
        qi, qj = corners[i][:, crossing], corners[j][:, crossing]
        point = qi + (qj - qi) * (ai / (ai - aj))
        for k in range(2):
            side = face[k] @ point
            low[k, crossing] = np.where(side <= 0.0, -np.inf, low[k, crossing])
            high[k, crossing] = np.where(side >= 0.0, np.inf, high[k, crossing])
    np.maximum(low, -1.0, out=low)
    np.minimum(high, 1.0, out=high)
    keep = (low[0] <= high[0]) & (low[1] <= high[1])
    boxes = Boxes(near, low, high, affine)
    return boxes if keep.all() else boxes.pick(keep)


def cube_face(q: FloatArray) -> IntArray:
    """The cube face (index into :data:`CUBE_FACES`) of each (3, N) direction ``q``: its
    largest coordinate's axis and sign."""
    size = np.abs(q)
    x_first = (size[0] >= size[1]) & (size[0] >= size[2])
    y_first = ~x_first & (size[1] >= size[2])
    z_first = ~(x_first | y_first)
    return (2 * y_first + 4 * z_first + (((x_first & (q[0] < 0.0)) | (y_first & (q[1] < 0.0)))
                                         | (z_first & (q[2] < 0.0)))).astype(np.int64)


def cube_boxes(corners: list[FloatArray], normals: FloatArray) -> tuple[Boxes, ...]:
    """:func:`face_boxes` on every cube face. A triangle whose three corners lie in one
    face's pyramid lies in it wholly (the pyramid is convex), so only that face sees it;
    the others (crossing from face to face) are boxed on each face."""
    faces = [cube_face(q) for q in corners]
    alone = (faces[0] == faces[1]) & (faces[1] == faces[2])
    crossing = np.flatnonzero(~alone)
    shared = [face_boxes([q[:, crossing] for q in corners], normals[:, crossing], face) for face in CUBE_FACES]
    out = []
    for index, face in enumerate(CUBE_FACES):
        mine = np.flatnonzero(alone & (faces[0] == index))
        own = face_boxes([q[:, mine] for q in corners], normals[:, mine], face)
        other = shared[index]
        out.append(Boxes(np.concatenate([mine[own.triangle], crossing[other.triangle]]),
                         np.concatenate([own.low, other.low], axis=1), np.concatenate([own.high, other.high], axis=1),
                         np.concatenate([own.affine, other.affine], axis=1)))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Converging:
    """Rays from samples toward the point ``position`` (a point, spot or area light): the
    segment from the light ``X + s·(o − X)``, ``s`` in ``(0, 1 − ε/|o − X|)``, which meets a
    triangle's plane ``n·(x − X) = c'`` at ``s = c'/(n·(o − X))``. The triangles are
    projected from ``X`` onto the six faces of a cube about it, once, at construction."""

    occluders: Occluders
    position: FloatArray

    def __post_init__(self) -> None:
        x = np.asarray(self.position, np.float64).reshape(3)
        object.__setattr__(self, "position", x)
        occ = self.occluders
        corners = [occ.corner(k) - x[:, None] for k in range(3)]  # (3, T) each, from the light
        object.__setattr__(self, "_faces", cube_boxes(corners, occ.planes[:3]))
        planes = occ.planes
        object.__setattr__(self, "_offset", planes[3] - planes[:3].T @ x)  # c' = c − n·X

    def blocked(self, origins: FloatArray, epsilon: float) -> np.ndarray:
        origins = np.asarray(origins, np.float64).reshape(-1, 3)
        if not len(origins) or not len(self.occluders):
            return np.zeros(len(origins), bool)
        q = origins.T - self.position[:, None]  # (3, N) from the light
        # Bands of the direction's angle about the light's z axis: each band sees its share of
        # the cube's faces.
        return in_bands(lambda part: self._blocked(q[:, part], epsilon), np.arctan2(q[1], q[0]), len(origins))

    def _blocked(self, q: FloatArray, epsilon: float) -> np.ndarray:
        out = np.zeros(q.shape[1], bool)
        distance = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
        face = cube_face(q)
        for index in range(len(CUBE_FACES)):
            mine = np.flatnonzero((face == index) & (distance > 2.0 * epsilon))
            if len(mine) and len(self._faces[index].triangle):
                out[mine] = self._face(index, q[:, mine], distance[mine], epsilon)
        return out

    def _face(self, index: int, q: FloatArray, distance: FloatArray, epsilon: float) -> np.ndarray:
        """The rays of the samples ``q`` (3, K) from the light whose directions lie in cube face
        ``index``, against the triangles boxed on that face."""
        out = np.zeros(q.shape[1], bool)
        boxes, normals = self._faces[index], self.occluders.planes[:3]
        local = CUBE_FACES[index] @ q
        px, py = local[0] / local[2], local[1] / local[2]
        pairs = candidates(px, py, boxes)
        if not len(pairs.triangle):
            return out
        sorted_q = np.take(q, pairs.order, axis=1)  # runs of pairs read these in order
        reach = 1.0 - epsilon / distance[pairs.order]
        for box, slot in pairs.groups():
            triangle = boxes.triangle[box]
            toward = np.take(normals[0], triangle) * np.take(sorted_q[0], slot)
            for k in (1, 2):
                toward += np.take(normals[k], triangle) * np.take(sorted_q[k], slot)
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.take(self._offset, triangle) / toward
            meets = np.flatnonzero((s > 0.0) & (s < np.take(reach, slot)))
            if not len(meets):
                continue
            sample = pairs.order[slot[meets]]

            def point(pick, s=s, meets=meets, sample=sample):
                return self.position[:, None] + s[meets[pick]] * q[:, sample[pick]]

            out[sample[hits(self.occluders, boxes, box[meets], px[sample], py[sample], point)]] = True
        return out
