"""UDIM tiles: which tiles a set of UV triangles reaches (numpy, no bpy).

Tile ``1001 + u + 10·v`` holds the UV square ``[u, u+1) × [v, v+1)`` for ``0 ≤ u < 10``
and ``0 ≤ v < 100`` (tiles 1001–2000, as Blender numbers them). A tile is baked like an
ordinary image from the UVs shifted by its offset, ``uv − (u, v)``; the rasteriser clips
each shifted triangle to the 0–1 square (``shading.raster``), so a triangle crossing a
tile border bakes its part into each tile and no texel belongs to two tiles.
"""

from __future__ import annotations

import numpy as np

from .mesh import FloatArray, IntArray

FIRST = 1001
COLUMNS = 10  # tiles per row of the UDIM grid
ROWS = 100  # 1001–2000


def tile_number(u: int, v: int) -> int:
    """The UDIM number of the tile at column ``u``, row ``v``: ``1001 + u + 10·v``."""
    return FIRST + int(u) + COLUMNS * int(v)


def tile_offset(number: int) -> tuple[int, int]:
    """The (u, v) of tile ``number``'s lower-left corner: ``((n − 1001) mod 10, (n − 1001) div 10)``."""
    index = int(number) - FIRST
    if not 0 <= index < COLUMNS * ROWS:
        raise ValueError(f"{number} is no UDIM tile (1001–{FIRST + COLUMNS * ROWS - 1})")
    return index % COLUMNS, index // COLUMNS


def candidate_tiles(uv: FloatArray) -> tuple[IntArray, int]:
    """The tiles that (T, 3, 2) UV triangles may cover, sorted; and how many triangles reach
    past the grid (u < 0, u > 10, v < 0 or v > 100), whose parts there bake nothing.

    Per triangle the tiles of its bounding box: columns ``floor(min u)`` to ``ceil(max u) − 1``
    (a box ending exactly on a tile border does not reach the next tile: texel centres
    never lie on it), likewise rows. A tile listed may still get no texel (a thin sliver);
    the caller drops those after rasterising.
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 3, 2)
    if not len(uv):
        return np.empty(0, np.int64), 0
    lo, hi = uv.min(axis=1), uv.max(axis=1)  # (T, 2)
    outside = int(np.count_nonzero((lo < 0).any(axis=1) | (hi[:, 0] > COLUMNS) | (hi[:, 1] > ROWS)))
    first = np.floor(lo).astype(np.int64)
    last = np.ceil(hi).astype(np.int64) - 1
    last = np.maximum(last, first)  # a box of zero width still names its tile
    first = np.maximum(first, 0)  # the parts inside the grid; a box wholly outside spans nothing
    last = np.minimum(last, np.array([COLUMNS - 1, ROWS - 1]))
    counts = np.maximum(last - first + 1, 0)  # (T, 2): columns and rows spanned inside the grid
    spans = counts[:, 0] * counts[:, 1]
    keep = spans > 0
    if not keep.any():
        return np.empty(0, np.int64), outside
    first, counts, spans = first[keep], counts[keep], spans[keep]
    # Every (column, row) of every box, laid out with repeat rather than a loop over triangles.
    owner = np.repeat(np.arange(len(spans)), spans)
    step = np.arange(int(spans.sum())) - np.repeat(np.cumsum(spans) - spans, spans)
    u = first[owner, 0] + step % counts[owner, 0]
    v = first[owner, 1] + step // counts[owner, 0]
    return np.unique(FIRST + u + COLUMNS * v), outside
