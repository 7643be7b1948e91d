"""Bake margin: extend covered texels' colours outward into uncovered ones.

As Blender's "Extend" bake margin (``IMB_filter_extend``, which Cycles' bake runs): ring
by ring, each uncovered texel with a filled 4-neighbour (left, right, below, above) takes
the weighted mean colour of its filled 8-neighbours, the four beside it weighing 2 and the
four diagonal ones 1, all read as the ring before left them; ``margin`` rings in all, so
the margin reaches ``margin`` texels out in a diamond (L1 distance), and seams survive
mip-mapping and filtering. Only the frontier is touched each ring, never the whole image.
(Until a stranger's pass measured Cycles' margin, this grew a square of equal weights: 960
texels where Cycles filled 588 around one rotated island at margin 6, their shared texels
up to 0.80 apart.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def extend_margin(rgba: NDArray[np.float32], filled: NDArray[np.bool_], width: int, height: int, margin: int) -> int:
    """Grow the filled region of a (W·H, 4) image by ``margin`` texels, in place.

    ``filled`` (W·H,) marks covered texels and is updated; grown texels get alpha 1.
    Returns how many texels the margin filled.
    """
    if margin <= 0:
        return 0
    texels, store = _rows_of(rgba)
    total = 0
    few_empty = filled.size - np.count_nonzero(filled) <= SPARSE_SHARE * filled.size
    # The first ring is the empty texels next to a filled one: found from the empty texels when
    # they are few (no frontier over the image), else around the filled region's frontier.
    # Each later ring is the empty neighbours of the ring before, whose neighbour table it has.
    table = None if few_empty else _neighbour_table(_boundary(filled, width, height), width, height)
    stamp = np.empty(filled.size, np.int32) if table is not None or margin > 1 else None
    for _ in range(int(margin)):
        if table is None:
            candidates = _empty_next_to_filled(filled, width, height)
        else:
            around = table.ravel()
            around = around[around >= 0]
            candidates = _distinct(around[~filled[around]], stamp)
        if not len(candidates):
            break
        table = _neighbour_table(candidates, width, height)  # (C, 8), -1 outside the image
        valid = table >= 0
        source = np.where(valid, table, 0)
        use = valid & filled[source]
        beside = use[:, SIDES].any(axis=1)  # only a texel with a filled 4-neighbour grows this ring
        if not beside.all():
            candidates, table, source, use = candidates[beside], table[beside], source[beside], use[beside]
            if not len(candidates):
                break
        weight = use * WEIGHTS
        sums = np.einsum("cn,cnk->ck", weight, texels(source).reshape(len(candidates), len(OFFSETS), 4))
        grown = sums / weight.sum(axis=1, keepdims=True)
        grown[:, 3] = 1.0
        store(candidates, grown)
        filled[candidates] = True
        total += len(candidates)
    return total


# The first ring from the empty texels when at most this share of the image is empty (a bake
# that covers most of it: the bench sphere at 4096² leaves 65,536 of 16.7M; its margin took
# 52 against 75 ms), else from the filled region's frontier over the whole image.
SPARSE_SHARE = 1 / 16
# Texels negated at a time when listing the empty ones: a 1 MiB temporary, not the image's size.
EMPTY_BLOCK = 1 << 20


RGBA_RECORD = np.dtype((np.void, 16))  # one float32 RGBA texel


def _rows_of(rgba: NDArray[np.float32]):
    """Functions that read ``rgba[index]`` as (…, 4) float32 and write ``rgba[index] = rows``:
    whole 16-byte texels at a time where the image is contiguous float32 RGBA (a texel's
    eight neighbours: 2.2 against 14.4 ms for 30,000 texels by float indexing)."""
    if rgba.dtype == np.float32 and rgba.ndim == 2 and rgba.shape[1] == 4 and rgba.flags.c_contiguous:
        records = rgba.view(RGBA_RECORD).reshape(-1)

        def read(index):
            return records[index].view(np.float32).reshape(*np.shape(index), 4)

        def write(index, rows):
            records[index] = np.ascontiguousarray(rows, np.float32).view(RGBA_RECORD).reshape(-1)

        return read, write

    def write_plain(index, rows):
        rgba[index] = rows

    return (lambda index: rgba[index]), write_plain


def _distinct(texels: NDArray[np.int64], stamp: NDArray[np.int32]) -> NDArray[np.int64]:
    """``texels`` without repeats, in the order of a kept occurrence of each (which one does
    not matter: a ring's texels are each lit from the rings before it, not from each
    other). ``stamp`` (one int32 per texel, any contents) marks each texel with a position of
    it: linear in ``texels``, where ``np.unique`` sorted them (the margin of Spot's unwrap at
    2048²: 189 ms of sorting over 16 rings)."""
    order = np.arange(len(texels), dtype=np.int32)
    stamp[texels] = order
    return texels[stamp[texels] == order]


def _empty_texels(filled: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The empty texels, in order, negated a block at a time."""
    return np.concatenate([np.flatnonzero(~filled[start:start + EMPTY_BLOCK]) + start
                           for start in range(0, filled.size, EMPTY_BLOCK)])


def _empty_next_to_filled(filled: NDArray[np.bool_], width: int, height: int) -> NDArray[np.int64]:
    """The empty texels with a filled 8-neighbour, in order: the first ring's texels, which
    are the empty neighbours of :func:`_boundary`'s texels."""
    empty = _empty_texels(filled)
    table = _neighbour_table(empty, width, height)
    return empty[(filled[np.where(table >= 0, table, 0)] & (table >= 0)).any(axis=1)]


def _boundary(filled: NDArray[np.bool_], width: int, height: int) -> NDArray[np.int64]:
    """Filled texels with at least one unfilled 8-neighbour (or on the image's edge), in order.

    A texel is inside when its 3×3 block is filled: the block's AND is that of each row's
    three texels, then of three rows (four passes over the image, not nine of a padded copy:
    41 → 26 ms at 4096²)."""
    grid = filled.reshape(height, width)
    across = np.zeros_like(grid)  # each texel's own row: it and its left and right neighbours filled
    if width > 2:
        np.logical_and(grid[:, :-2], grid[:, 1:-1], out=across[:, 1:-1])
        across[:, 1:-1] &= grid[:, 2:]
    inner = np.zeros_like(grid)  # and the rows above and below: the whole 3×3 block
    if height > 2:
        np.logical_and(across[:-2], across[1:-1], out=inner[1:-1])
        inner[1:-1] &= across[2:]
    np.logical_not(inner, out=inner)
    inner &= grid
    return np.flatnonzero(inner)


OFFSETS = ((-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1))
SIDES = [k for k, (di, dj) in enumerate(OFFSETS) if di == 0 or dj == 0]  # the 4-neighbours' columns
WEIGHTS = np.array([2.0 if di == 0 or dj == 0 else 1.0 for di, dj in OFFSETS], np.float32)  # Blender's 1-2-1


def _neighbour_table(texels: NDArray[np.int64], width: int, height: int) -> NDArray[np.int64]:
    """The 8-neighbours of each texel; -1 past the image's edge."""
    i, j = texels % width, texels // width
    table = np.empty((len(texels), len(OFFSETS)), np.int64)
    for column, (di, dj) in enumerate(OFFSETS):
        ni, nj = i + di, j + dj
        inside = (ni >= 0) & (ni < width) & (nj >= 0) & (nj < height)
        table[:, column] = np.where(inside, nj * width + ni, -1)
    return table
