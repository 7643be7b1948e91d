"""Image textures as Cycles samples them: the diffuse colour ``Od`` read from an image.

docs/theory.md, "Textured Od". A :class:`Texture` holds an image's pixels as Blender
stores them (rows from the bottom; 8-bit sRGB images sRGB-encoded, everything else
linear) and the Image Texture node's interpolation and extension. :func:`sample` looks it
up at UVs the way Cycles' CPU kernel does (measured against Cycles' own bakes, bpy 5.0.1):

- texel ``(i, j)`` covers ``[i/W, (i+1)/W) × [j/H, (j+1)/H)``; its centre is
  ``((i + ½)/W, (j + ½)/H)``;
- ``Closest``: the texel containing the UV;
- ``Linear``: bilinear between the four texels around ``(u·W − ½, v·H − ½)``;
- ``Cubic`` (and ``Smart``, which Cycles' CPU kernel samples as Cubic): the uniform cubic
  B-spline over the 4×4 texels around that point;
- the neighbours a lookup needs beyond the border come from the extension: ``REPEAT``
  wraps them, ``EXTEND`` repeats the edge texel, ``CLIP`` reads black (0) outside,
  ``MIRROR`` reflects (``…, 1, 0 | 0, 1, …``);
- the interpolation is done on the stored values and only then decoded: an 8-bit sRGB
  texture is interpolated sRGB-encoded (measured: decoding first is off by p99 0.15);
- UDIM: the tile is ``1001 + ⌊u⌋₀ + 10·⌊v⌋₀`` where ``⌊·⌋₀`` truncates toward zero, as
  Cycles does (so ``u`` in (−1, 0) reads tile 1001, wrapped by the extension); the lookup
  is in the tile's own coordinates ``(u − ⌊u⌋₀, v − ⌊v⌋₀)``; a UV whose tile the image does
  not have, or with no tile number (``u ≥ 10``, ``u ≤ −1`` or ``v ≤ −1``), reads Cycles'
  missing-texture magenta.

Everything here is numpy; the bridge (``blender/textures.py``) reads the pixels once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .color import srgb_decode
from .mesh import FloatArray, IntArray
from .vectors import column_bounds

INTERPOLATIONS = ("Closest", "Linear", "Cubic", "Smart")  # the Image Texture node's names
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")
MISSING = (1.0, 0.0, 1.0)  # what Cycles shows for an image it cannot read (a missing UDIM tile)
FIRST_TILE = 1001

# Texel coordinates are clamped to this many texels either side before they are turned
# into integers: far beyond any real image, and it keeps huge or infinite UVs from
# overflowing the integer conversion (NaN UVs read texel 0).
_FAR = float(1 << 40)


@dataclass(frozen=True, eq=False)
class Texture:
    """One image as an Image Texture node samples it.

    ``pixels``: (H, W, C) float32 as stored (C ≥ 3; only RGB is read), rows from the
    bottom. ``srgb``: the values are sRGB-encoded (8-bit sRGB images) and are decoded after
    interpolation. ``tiles``: for a UDIM image, tile number → its (H, W, C) pixels; then
    ``pixels`` is unused. ``name`` is for messages.
    """

    pixels: np.ndarray | None = None
    srgb: bool = False
    interpolation: str = "Linear"
    extension: str = "REPEAT"
    tiles: dict[int, np.ndarray] | None = field(default=None)
    name: str = ""

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"unknown interpolation {self.interpolation!r}")
        if self.extension not in EXTENSIONS:
            raise ValueError(f"unknown extension {self.extension!r}")
        if (self.pixels is None) == (self.tiles is None):
            raise ValueError("a texture has either pixels or UDIM tiles")
        for pixels in self._images().values():
            if pixels.ndim != 3 or pixels.shape[2] < 3 or not pixels.shape[0] or not pixels.shape[1]:
                raise ValueError(f"texture pixels must be (H, W, 3 or 4) with H, W > 0, not {pixels.shape}")

    def _images(self) -> dict[int, np.ndarray]:
        return self.tiles if self.tiles is not None else {FIRST_TILE: self.pixels}

    @cached_property
    def _rgb(self) -> dict[int, tuple[np.ndarray, int, int]]:
        """Each image's RGB as (H·W, 3) float32 rows for ``take``, with its width and height."""
        out = {}
        for number, pixels in self._images().items():
            height, width = pixels.shape[:2]
            rgb = np.ascontiguousarray(np.asarray(pixels, np.float32)[:, :, :3]).reshape(-1, 3)
            out[number] = (rgb, width, height)
        return out

    @cached_property
    def largest(self) -> np.ndarray:
        """(3,) the largest linear value of each channel anywhere in the image: no sample
        exceeds it (the interpolations' weights are non-negative and sum to 1)."""
        tops = np.max([column_bounds(rgb)[1] if len(rgb) else np.zeros(3) for rgb, _, _ in self._rgb.values()], axis=0)
        tops = np.where(np.isfinite(tops), tops, np.inf)
        return _decode(np.maximum(tops.astype(np.float64), 0.0), self.srgb)

    def tile_numbers(self, uv: FloatArray) -> IntArray:
        """The UDIM tile each UV reads (``1001 + tu + 10·tv``, truncated), or 0 where none can."""
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        tu, tv = (np.trunc(np.clip(np.nan_to_num(uv[:, k]), -_FAR, _FAR)) for k in (0, 1))
        valid = (tu >= 0) & (tu < 10) & (tv >= 0) & (tv < _FAR)
        return np.where(valid, FIRST_TILE + tu + 10 * tv, 0).astype(np.int64)


def sample(texture: Texture, uv: FloatArray) -> np.ndarray:
    """``Od`` at each UV: (N, 3) float64 linear RGB, as Cycles samples ``texture`` there;
    below 0 (a wide-gamut texture in Blender's Rec.709 working space) it is 0, as Cycles'
    Principled BSDF takes it: clamped after interpolation (measured: an ACEScg texture,
    Linear, matched Cycles to 3.3e-4 so, and was 0.46 off when its texels were clamped
    first)."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    images = texture._rgb
    if texture.tiles is None:
        rgb, width, height = images[FIRST_TILE]
        return np.maximum(_decode(_lookup(rgb, width, height, uv, texture), texture.srgb), 0.0)
    out = np.empty((len(uv), 3))
    out[:] = MISSING
    numbers = texture.tile_numbers(uv)
    for number in np.unique(numbers):
        if number not in images:
            continue
        rgb, width, height = images[int(number)]
        where = np.flatnonzero(numbers == number)
        offset = np.array([(number - FIRST_TILE) % 10, (number - FIRST_TILE) // 10], np.float64)
        out[where] = _decode(_lookup(rgb, width, height, uv[where] - offset, texture), texture.srgb)
    return np.maximum(out, 0.0)


def missing_tiles(texture: Texture, uv: FloatArray) -> dict[int, int]:
    """For a UDIM texture: how many of the UVs read each tile it does not have (0: no tile at all)."""
    if texture.tiles is None:
        return {}
    numbers, counts = np.unique(texture.tile_numbers(uv), return_counts=True)
    return {int(n): int(c) for n, c in zip(numbers, counts, strict=True) if int(n) not in texture.tiles}


def _decode(values: FloatArray, srgb: bool) -> FloatArray:
    return srgb_decode(values) if srgb else values


def _lookup(rgb: np.ndarray, width: int, height: int, uv: FloatArray, texture: Texture) -> FloatArray:
    """Stored RGB interpolated at the UVs (not decoded)."""
    x = np.clip(np.nan_to_num(uv[:, 0] * width), -_FAR, _FAR)
    y = np.clip(np.nan_to_num(uv[:, 1] * height), -_FAR, _FAR)
    extension = texture.extension
    if texture.interpolation == "Closest":
        return _fetch(rgb, width, height, np.floor(x).astype(np.int64), np.floor(y).astype(np.int64), extension)
    x -= 0.5
    y -= 0.5
    ix, iy = np.floor(x), np.floor(y)
    tx, ty = x - ix, y - iy
    ix, iy = ix.astype(np.int64), iy.astype(np.int64)
    if texture.interpolation == "Linear":
        wx, wy = (1.0 - tx, tx), (1.0 - ty, ty)
        offsets = (0, 1)
    else:  # Cubic, Smart: the uniform cubic B-spline
        wx, wy = _bspline(tx), _bspline(ty)
        offsets = (-1, 0, 1, 2)
    columns = [_wrap(ix + dx, width, extension) for dx in offsets]
    out = np.zeros((len(uv), 3))
    for wy_k, dy in zip(wy, offsets, strict=True):
        rows, row_inside = _wrap(iy + dy, height, extension)
        for wx_k, (cols, col_inside) in zip(wx, columns, strict=True):
            weight = wy_k * wx_k
            if row_inside is not None:
                weight = weight * (row_inside & col_inside)
            out += np.take(rgb, rows * width + cols, axis=0) * weight[:, None]
    return out


def _fetch(rgb, width: int, height: int, ix: IntArray, iy: IntArray, extension: str) -> FloatArray:
    """The texels at integer coordinates, through the extension."""
    cols, col_inside = _wrap(ix, width, extension)
    rows, row_inside = _wrap(iy, height, extension)
    values = np.take(rgb, rows * width + cols, axis=0).astype(np.float64)
    if row_inside is not None:
        values *= (row_inside & col_inside)[:, None]
    return values


def _wrap(index: IntArray, size: int, extension: str) -> tuple[IntArray, np.ndarray | None]:
    """Texel indices inside [0, size) for any integer index, and (CLIP only) which were inside."""
    if extension == "REPEAT":
        return np.mod(index, size), None
    if extension == "MIRROR":
        folded = np.mod(np.where(index < 0, -index - 1, index), 2 * size)
        return np.where(folded >= size, 2 * size - 1 - folded, folded), None
    clamped = np.clip(index, 0, size - 1)
    if extension == "EXTEND":
        return clamped, None
    return clamped, (index >= 0) & (index < size)  # CLIP


def _bspline(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The four uniform cubic B-spline weights at fraction ``t`` (texels −1, 0, 1, 2)."""
    s = 1.0 - t
    t2 = t * t
    t3 = t2 * t
    return s * s * s / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0, (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0


@dataclass(frozen=True, eq=False)
class SurfaceTextures:
    """Which material rows of a surface take ``Od`` from a texture, and the UVs they read.

    ``textures``: one per material row, None where the row's ``Od`` is the table's.
    ``uv_maps``: per row, the index into ``corner_uvs`` of the UV map its texture reads
    (ignored for untextured rows). ``corner_uvs``: (L, 2) UVs of every face corner, one
    array per UV map in use.
    """

    textures: tuple[Texture | None, ...]
    uv_maps: tuple[int, ...]
    corner_uvs: tuple[FloatArray, ...]

    def __post_init__(self) -> None:
        if len(self.textures) != len(self.uv_maps):
            raise ValueError("one UV map index per material row")
        for texture, uv_map in zip(self.textures, self.uv_maps, strict=True):
            if texture is not None and not 0 <= uv_map < len(self.corner_uvs):
                raise ValueError(f"texture '{texture.name}' reads UV map {uv_map}, which is not given")

    @cached_property
    def textured(self) -> np.ndarray:
        """(M,) True for the material rows whose ``Od`` is a texture."""
        return np.array([t is not None for t in self.textures], bool)

    def largest_diffuse(self, table_diffuse: FloatArray) -> FloatArray:
        """(M, 3) per material row, the largest ``Od`` a sample of it can have."""
        out = np.array(table_diffuse, np.float64).reshape(-1, 3)
        for row in np.flatnonzero(self.textured):
            out[row] = self.textures[row].largest
        return out

    def diffuse(self, rows: IntArray, table_diffuse: FloatArray, uv_at) -> FloatArray | None:
        """``Od`` of samples of material ``rows``: the texture at their UV, or the table's.

        ``uv_at(corner_uvs, picked)`` gives the UVs, from one UV map's per-corner UVs, of the
        samples with indices ``picked``. Returns (N, 3) float64, or None when no sample
        is textured (then every ``Od`` is the table's and nothing was computed).
        """
        rows = np.asarray(rows, np.int64).ravel()
        if not len(rows) or not np.any(self.textured[rows]):
            return None
        out = np.asarray(table_diffuse, np.float64)[rows]
        for row in np.flatnonzero(self.textured):
            picked = np.flatnonzero(rows == row)
            if len(picked):
                uv = uv_at(self.corner_uvs[self.uv_maps[row]], picked)
                out[picked] = sample(self.textures[row], uv)
        return out
