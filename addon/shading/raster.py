"""Triangles → texel samples in UV space (docs/theory.md, "Texels: the UV rasteriser").

Texel ``(i, j)`` (row ``j`` counted from the bottom, as Blender stores pixels) has its
centre at ``uv = ((i + ½)/W, (j + ½)/H)`` and belongs to the triangle whose UV image
contains that centre. Coverage is decided exactly, in integers: UVs are snapped to
1/256 of a texel and the edge functions are evaluated in int64, with a top-left rule
for centres that lie on an edge, so a texel on an edge shared by two triangles is
shaded exactly once. Barycentric weights are then computed in float64 from the
unsnapped UVs.

Parts of triangles outside the 0–1 UV square are clipped (not wrapped): they bake nothing.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from . import parallel
from .mesh import FloatArray, IntArray

SUBPIXEL = 256  # fixed-point steps per texel: coverage is exact at this precision
HALF = SUBPIXEL // 2
# Texels per chunk: bounds the temporaries (~100 MB) and sets how often a bake can show
# progress or be cancelled (every ~0.05 s at 1024²).
CANDIDATES = 1 << 18
# Triangles per piece of the per-triangle set-up (edge functions, barycentric maps, boxes),
# a job each: its few dozen temporaries of this many numbers stay in cache.
SETUP_TRIANGLES = 1 << 14
# Texels laid out per pass, straight into the chunk's arrays: the layout's dozen temporaries
# (512 KB each) stay near the 1 MiB L2, where passes over a whole chunk (2 MB an array at 2^18
# texels) miss it and fault fresh pages in (bench/README.md, the raster; 2^13–2^16 measured
# alike on one thread, and 2^16 a little faster than 2^15 on two, where each numpy call takes
# the GIL back). The spans gained nothing from such pieces (0.97–1.02).
LAYOUT_TEXELS = 1 << 16


@dataclass(frozen=True, eq=False)
class TexelSamples:
    """Covered texels of one chunk: flat index ``j·W + i``, triangle, barycentric weights."""

    texel: IntArray  # (S,)
    triangle: IntArray  # (S,)
    bary: FloatArray  # (S, 3): weights of the triangle's corners 0, 1, 2

    def __len__(self) -> int:
        return len(self.texel)


@dataclass(frozen=True)
class Block:
    """Triangles ``first`` to ``stop`` (excluded) of set-up piece ``piece``, their texel
    rows ``row_lo`` to ``row_hi`` only (a triangle too large for one block is cut into bands
    of rows, each a block)."""

    piece: int
    first: int
    stop: int
    row_lo: int
    row_hi: int


@dataclass(frozen=True, eq=False)
class _SetUp:
    """One piece's per-triangle terms, channel-major: each edge's float terms ((3, t) each,
    :func:`_float_edge_terms`), the six barycentric maps ((t,) each), each box's first and last texel
    column and row (4, t), whether each has no area, and the piece cut into blocks."""

    edges: tuple[np.ndarray, ...]
    affine: tuple[np.ndarray, ...]
    ranges: np.ndarray
    degenerate: np.ndarray
    blocks: list[Block]


class UVRaster:
    """The texel samples of a set of UV triangles on a ``width × height`` image.

    ``uv`` is (T, 3, 2) in UV units (0–1). ``degenerate`` counts the triangles of zero
    UV area (at the fixed-point precision), which cover nothing and are skipped.

    Each triangle is cut into rows of texel centres; on a row, each edge function is
    linear in the column, so the covered span follows exactly from integer division —
    no texel outside the triangle is ever generated — and texels and barycentric weights
    are laid out along the spans with ``np.repeat`` rather than gathered.

    The triangles are set up in pieces of :data:`SETUP_TRIANGLES`, each independent of
    the others, and :meth:`begin` starts them all on the pool (a caller with other work
    meanwhile: the image target, while it computes the normals and its model's set-up);
    each piece is cut into :class:`Block` s by its triangles' boxes, and each block is
    rasterised on its own, so that blocks too run on any thread.
    """

    def __init__(self, uv: FloatArray, width: int, height: int, candidates: int = CANDIDATES):
        if width < 1 or height < 1:
            raise ValueError("an image needs at least one texel")
        self.width, self.height = int(width), int(height)
        self.candidates = max(int(candidates), 1)
        self._uv = np.asarray(uv, np.float64).reshape(-1, 3, 2)
        self._pieces = parallel.chunk_slices(len(self._uv), SETUP_TRIANGLES)
        self._set_ups: list[Callable[[], _SetUp]] = [
            functools.cache(functools.partial(self._set_up, k)) for k in range(len(self._pieces))
        ]

    def begin(self) -> None:
        """Start every piece's set-up on the pool (``parallel.background``; inline, when
        first asked for, on one thread or inside a worker)."""
        self._set_ups = [parallel.background(self._set_up, k) for k in range(len(self._pieces))]

    @property
    def degenerate(self) -> int:
        return sum(int(np.count_nonzero(set_up().degenerate)) for set_up in self._set_ups)

    def blocks(self) -> list[Block]:
        """The blocks of about ``candidates`` texels at most (counting each triangle's whole
        box of texel centres, an upper bound of what it covers) and ``candidates / 2`` rows:
        the unit of work that :meth:`block_samples` turns into texels, so blocks can run on
        several threads and give the same texels in the same order."""
        return [block for set_up in self._set_ups for block in set_up().blocks]

    def block_samples(self, block: Block) -> list[TexelSamples]:
        """The covered texels of one block, about ``candidates`` per chunk (rows with long
        spans split the block further); chunks with no texel are left out."""
        set_up = self._set_ups[block.piece]()
        base = self._pieces[block.piece].start
        local = slice(block.first - base, block.stop - base)
        ranges = set_up.ranges[:, local].copy()
        ranges[2] = np.maximum(ranges[2], block.row_lo)
        ranges[3] = np.minimum(ranges[3], block.row_hi)
        owner, row, column_lo, column_hi = _plan_rows(ranges, set_up.degenerate[local])
        owner += local.start  # the piece's numbering, which its terms' columns follow
        lo, hi = _spans(set_up.edges, owner, row, column_lo, column_hi)
        counts = np.maximum(hi - lo + 1, 0)
        ends = np.cumsum(counts)
        first, out = 0, []
        while first < len(counts):
            start = ends[first - 1] if first else 0
            stop = max(int(np.searchsorted(ends, start + self.candidates, side="right")), first + 1)
            part = slice(first, stop)
            samples = _lay_out(set_up.affine, self.width, owner[part], row[part], lo[part], counts[part], base)
            if len(samples):
                out.append(samples)
            first = stop
        return out

    def chunks(self) -> Iterator[TexelSamples]:
        """Covered texels, about ``candidates`` at a time (one thread, block by block)."""
        for block in self.blocks():
            yield from self.block_samples(block)

    def _set_up(self, k: int) -> _SetUp:
        """Piece ``k``'s per-triangle terms and its blocks."""
        piece = self._pieces[k]
        x, y, fx, fy = _snapped(self._uv[piece], self.width, self.height)
        area2 = _doubled_area(fx, fy)
        degenerate = area2 == 0
        # Counter-clockwise corners for the coverage test: the interior is left of each edge.
        clockwise = area2 < 0
        for f in (fx, fy):
            f[1], f[2] = np.where(clockwise, f[2], f[1]), np.where(clockwise, f[1], f[2])
        fx, fy = _rising_edge_first(fx, fy)
        edges = _float_edge_terms(*_edge_functions(fx, fy))
        with np.errstate(over="ignore", invalid="ignore"):  # zero-area ones overflow; they have no rows
            affine = tuple(_barycentric_maps(x, y))
        ranges = np.array([*_centre_range(fx, self.width), *_centre_range(fy, self.height)])
        return _SetUp(edges, affine, ranges, degenerate, self._cut(k, ranges, degenerate))

    def _cut(self, k: int, ranges: np.ndarray, degenerate: np.ndarray) -> list[Block]:
        """Piece ``k`` in blocks: consecutive triangles of about ``candidates`` box texels and
        at most ``candidates / 2`` rows; a triangle whose box alone exceeds ``candidates`` is
        a block of its own, cut into bands of rows of about that many texels."""
        base = self._pieces[k].start
        column_lo, column_hi, row_lo, row_hi = ranges
        columns = np.maximum(column_hi - column_lo + 1, 0)
        rows = _row_counts(ranges, degenerate)
        box = columns * rows
        if not np.any(box):
            return []
        ends, row_ends = np.cumsum(box), np.cumsum(rows)
        half = max(self.candidates // 2, 1)
        big = np.flatnonzero(box > self.candidates)
        cuts = np.unique(
            np.concatenate(
                [
                    [0, len(box)],
                    np.searchsorted(ends, np.arange(self.candidates, int(ends[-1]), self.candidates), side="right"),
                    np.searchsorted(row_ends, np.arange(half, int(row_ends[-1]), half), side="right"),
                    big,
                    big + 1,
                ]
            )
        )
        blocks = []
        for first, stop in zip(cuts[:-1].tolist(), cuts[1:].tolist(), strict=True):
            if stop == first + 1 and box[first] > self.candidates:
                band = max(self.candidates // int(columns[first]), 1)
                for lo in range(int(row_lo[first]), int(row_hi[first]) + 1, band):
                    blocks.append(Block(k, base + first, base + stop, lo, min(lo + band - 1, int(row_hi[first]))))
            elif stop > first and ends[stop - 1] > (ends[first - 1] if first else 0):
                blocks.append(Block(k, base + first, base + stop, 0, self.height - 1))
        return blocks


def _snapped(uv: np.ndarray, width: int, height: int) -> tuple[np.ndarray, ...]:
    """The corners of (t, 3, 2) ``uv`` in texel units, channel-major (3 corners, t): x and y
    in float64, and fx and fy snapped to 1/256 of a texel in int64."""
    # Channel-major: every step is then a contiguous run per corner rather than a (t, 3, 2)
    # array's short inner loops.
    x = np.ascontiguousarray(uv[:, :, 0].T) * width
    y = np.ascontiguousarray(uv[:, :, 1].T) * height
    return x, y, np.rint(x * SUBPIXEL).astype(np.int64), np.rint(y * SUBPIXEL).astype(np.int64)


def _doubled_area(fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    return (fx[1] - fx[0]) * (fy[2] - fy[0]) - (fy[1] - fy[0]) * (fx[2] - fx[0])


def _spans(edges, tri, j, column_lo, column_hi):
    """Exact first and last covered column of each row (lo > hi when none).

    On a row, edge ``e`` is ``E(i) = slope·i + offset`` at the centre x = 256·i + 128;
    inside means E > 0, or E >= 0 on a top-left edge, i.e. ``slope·i + offset' >= 0``.
    A rising edge bounds i from below by ``ceil(t)``, a falling one from above by
    ``floor(t)``, with ``t = −offset'/slope``. In float64 this is exact: offset' and slope
    are integers below 2^53, so t is correctly rounded, and a quotient that is not an
    integer lies at least 1/|slope| > 2^-31 from one, far more than t's rounding error
    (< 2^-38 for |t| < 2^14), so ceil and floor land where exact arithmetic would. A
    flat edge (slope 0) gives t = −inf when it holds (no bound) and +inf when it fails
    (an empty row); 0/0 gives NaN, which fmax/fmin ignore, as they ignore the NaN that
    edge 1 carries where it bounds the other side. Edges 0 and 2 need no such mask: the
    set-up rotates each triangle's corners so that edge 0 is rising and edge 2 falling
    (:func:`_rising_edge_first`): 11 gathers a row instead of 15, and the same spans.
    """
    py = (j * SUBPIXEL + HALF).astype(np.float64)
    lo, hi = column_lo.astype(np.float64), column_hi.astype(np.float64)
    negated_slope, offset0, b, lower, upper = edges

    def t(e: int) -> np.ndarray:  # −(offset0 + b·py)/slope, the same number as (offset0 + b·py)/(−slope)
        return (np.take(offset0[e], tri) + np.take(b[e], tri) * py) / np.take(negated_slope[e], tri)

    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.fmax(lo, np.ceil(t(0)))  # edge 0 is rising (or flat): a lower bound
        hi = np.fmin(hi, np.floor(t(2)))  # edge 2 is falling: an upper bound
        t1 = t(1)
        lo = np.fmax(lo, np.ceil(t1) + np.take(lower[1], tri))
        hi = np.fmin(hi, np.floor(t1) + np.take(upper[1], tri))
    lo = np.minimum(lo, column_hi + 1)  # +inf: an empty row
    return lo.astype(np.int64), hi.astype(np.int64)


def _lay_out(affine: tuple[np.ndarray, ...], width: int, tri, j, lo, counts, first_triangle: int = 0) -> TexelSamples:
    """The texels of the spans, with barycentrics advanced by one column at a time; ``tri``
    numbers the triangles of ``affine``'s columns, the samples' from ``first_triangle``.

    Each texel's span is found once (one ``np.repeat`` of the span numbers); every
    per-span value is then gathered through it with ``np.take``, ~1.5× faster than
    repeating each value (measured at 1M texels), and the same numbers. The texels are
    laid out :data:`LAYOUT_TEXELS` at a time, whole spans each time, into the arrays
    the chunk returns; the weights go straight into their (3, S) array.
    """
    ends = np.cumsum(counts)
    total = int(ends[-1]) if len(ends) else 0
    starts = ends - counts
    m = [np.take(coefficient, tri) for coefficient in affine]  # b1, b2 = affine in (x, y)
    x0, y = lo + 0.5, j + 0.5
    start1 = m[0] * x0 + m[1] * y + m[2]
    start2 = m[3] * x0 + m[4] * y + m[5]
    first_texel = j * width + lo
    numbered = tri + first_triangle if first_triangle else tri
    texel, triangle = np.empty(total, first_texel.dtype), np.empty(total, tri.dtype)  # the dtypes np.take gave
    weights = np.empty((3, total))  # written in place: (S, 3) is its transpose, columns contiguous
    first = 0
    while first < len(counts):
        begin = int(starts[first])
        stop = max(int(np.searchsorted(ends, begin + LAYOUT_TEXELS, side="right")), first + 1)
        end = int(ends[stop - 1])
        if end > begin:
            span = np.repeat(np.arange(first, stop), counts[first:stop])
            step = np.arange(begin, end) - np.take(starts, span)
            steps = step.astype(np.float64)  # what m·step converts it to, once for both
            b1, b2 = weights[1, begin:end], weights[2, begin:end]
            np.add(np.take(start1, span), np.take(m[0], span) * steps, out=b1)
            np.add(np.take(start2, span), np.take(m[3], span) * steps, out=b2)
            np.subtract(1.0 - b1, b2, out=weights[0, begin:end])
            np.add(np.take(first_texel, span), step, out=texel[begin:end])
            np.take(numbered, span, out=triangle[begin:end], mode="clip")
        first = stop
    return TexelSamples(texel, triangle, weights.T)


def _centre_range(f: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """First and last texel index whose centre (256·k + 128) lies inside the corners' range
    (3, t), clamped to the image (first > last: none)."""
    lo = np.minimum(np.minimum(f[0], f[1]), f[2])
    hi = np.maximum(np.maximum(f[0], f[1]), f[2])
    return np.maximum(-((HALF - lo) // SUBPIXEL), 0), np.minimum((hi - HALF) // SUBPIXEL, size - 1)


def _plan_rows(ranges: np.ndarray, degenerate: np.ndarray):
    """Every (triangle, row) pair whose row of texel centres meets the triangle's box, in
    triangle order: the owner triangle, the row, and the box's first and last column.
    Triangles of zero UV area (``degenerate``) cover nothing and have no rows."""
    column_lo, column_hi, row_lo, _ = ranges
    rows = _row_counts(ranges, degenerate)
    owner = np.repeat(np.arange(len(rows)), rows)  # one repeat; the rest gathered through it (see _lay_out)
    row = np.take(row_lo - (np.cumsum(rows) - rows), owner) + np.arange(len(owner))
    return owner, row, np.take(column_lo, owner), np.take(column_hi, owner)


def _row_counts(ranges: np.ndarray, degenerate: np.ndarray) -> np.ndarray:
    """The rows of texel centres each triangle's box holds: 0 for an empty box or no area."""
    column_lo, column_hi, row_lo, row_hi = ranges
    return np.where((column_hi >= column_lo) & ~degenerate, np.maximum(row_hi - row_lo + 1, 0), 0)


def _rising_edge_first(fx: np.ndarray, fy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (3, t) counter-clockwise corners rotated so that edge 0 (corner 0→1) is rising or
    flat (its edge function grows with the column, a = −dy ≥ 0: it bounds a row's span from
    below) and edge 2 (2→0) falling (a < 0: from above). A triangle with area has both kinds
    (its edges' dy sum to 0 and are not all 0); a rotation keeps the winding and the three
    directed edges, so coverage is unchanged, and :meth:`UVRaster._spans` masks edge 1 only.
    (The barycentric maps keep the corners' own order: they come from the unrotated UVs.)"""
    falls = fy[[1, 2, 0]] - fy > 0  # per edge
    turn = np.where(~falls[0] & falls[2], 0, np.where(~falls[1] & falls[0], 1, 2))
    count = fx.shape[1]
    corner = (np.arange(3)[:, None] + turn) % 3 * count + np.arange(count)
    return np.take(fx, corner), np.take(fy, corner)


def _edge_functions(fx: np.ndarray, fy: np.ndarray):
    """Per edge (0→1, 1→2, 2→0) and triangle, (3, T) arrays: E(p) = a·px + b·py + c, exact
    in int64, and a bias of 0 on top-left edges, 1 elsewhere. A centre exactly on an edge
    belongs to the triangle for which that edge is a left edge (going down) or a top edge
    (going left); the bias turns E > 0 into E − 1 >= 0 on the others."""
    end = [1, 2, 0]
    dx, dy = fx[end] - fx, fy[end] - fy
    c = dy * fx - dx * fy
    top_left = (dy < 0) | ((dy == 0) & (dx < 0))
    return -dy, dx, c, (~top_left).astype(np.int64)


def _float_edge_terms(a, b, c, bias):
    """Per edge and triangle, in float64: the negated slope (−a·256), the row-independent
    part of the offset (a·128 + c − bias), b, and the masks that let only rising (or flat)
    edges bound a row from below and only falling ones from above (0 where they bound, NaN
    where not)."""
    # Negated in float64: a flat edge's −0.0 keeps t's sign (+0 in int64 would flip ±inf).
    negated_slope = -(a * SUBPIXEL).astype(np.float64)
    offset0 = (a * HALF + c - bias).astype(np.float64)
    lower = np.where(a >= 0, 0.0, np.nan)  # rising or flat
    upper = np.where(a < 0, 0.0, np.nan)  # falling
    return negated_slope, offset0, b.astype(np.float64), lower, upper


def _barycentric_maps(x: np.ndarray, y: np.ndarray) -> list[np.ndarray]:
    """Per triangle, ``b1 = m0·x + m1·y + m2`` and ``b2 = m3·x + m4·y + m5`` (texel units),
    from the unsnapped corners; ``b0 = 1 − b1 − b2``."""
    e1x, e1y, e2x, e2y = x[1] - x[0], y[1] - y[0], x[2] - x[0], y[2] - y[0]
    det = e1x * e2y - e1y * e2x
    inverse = 1.0 / np.where(det != 0.0, det, 1.0)
    m0, m1 = e2y * inverse, -e2x * inverse
    m3, m4 = -e1y * inverse, e1x * inverse
    return [m0, m1, -(m0 * x[0] + m1 * y[0]), m3, m4, -(m3 * x[0] + m4 * y[0])]
