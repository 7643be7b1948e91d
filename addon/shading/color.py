"""Colour models: linear RGB ↔ sRGB, 0–255 readouts, and naive CMYK (docs/theory.md, "Colour")."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def srgb_encode(linear: ArrayLike) -> NDArray[np.float64]:
    """IEC 61966-2-1 transfer function, linear → sRGB-encoded, input clamped to [0, 1]."""
    c = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


# One float32 RGBA texel or colour as a record: 12 bytes of RGB, then alpha.
_RGBA = np.dtype({"names": ["rgb", "a"], "formats": ["V12", "<f4"], "offsets": [0, 12], "itemsize": 16})


def opaque_rgba(rgb: ArrayLike) -> NDArray[np.float32]:
    """(N, 4) float32 ``(rgb, 1)`` of (N, 3) colours. Copied as 12-byte records, not as an
    (N, 3) block into an (N, 4) one, whose inner loop of three floats is ~3× slower
    (1M colours: 2.8 ms against 8.1, measured)."""
    rgb = np.ascontiguousarray(rgb, np.float32).reshape(-1, 3)
    rgba = np.empty((len(rgb), 4), np.float32)
    records = rgba.view(_RGBA).reshape(-1)
    records["rgb"] = rgb.view("V12").reshape(-1)
    records["a"] = 1.0
    return rgba


# Rec. 709 luminance weights of linear RGB (Blender's scene-linear primaries).
LUMINANCE = (0.2126, 0.7152, 0.0722)


def luminance(linear_rgb: ArrayLike) -> NDArray[np.float32]:
    """``Y = 0.2126·R + 0.7152·G + 0.0722·B`` of (N, 3) linear colours: one channel of a
    packed image (a grey colour is its own luminance)."""
    rgb = np.asarray(linear_rgb, np.float32)
    r, g, b = LUMINANCE
    return (r * rgb[:, 0] + g * rgb[:, 1] + b * rgb[:, 2]).astype(np.float32)


def srgb_decode(encoded: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`srgb_encode`."""
    c = np.clip(np.asarray(encoded, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))


def to_bytes(encoded: ArrayLike) -> NDArray[np.uint8]:
    """Values in [0, 1] (already encoded) → 0–255, rounded to nearest."""
    return np.round(np.clip(np.asarray(encoded, np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


def rgb_to_cmyk(rgb: ArrayLike) -> NDArray[np.float64]:
    """``K = 1 − max(R,G,B)``; ``C = (1−R−K)/(1−K)`` (likewise M, Y); ``C = M = Y = 0`` if K = 1.

    ``rgb`` is (..., 3) in [0, 1], the sRGB-encoded values a screen shows; returns (..., 4).
    """
    rgb = np.clip(np.asarray(rgb, np.float64), 0.0, 1.0)
    k = 1.0 - rgb.max(axis=-1)
    white = 1.0 - k
    safe = np.where(white > 0.0, white, 1.0)
    cmy = np.where(white[..., None] > 0.0, (1.0 - rgb - k[..., None]) / safe[..., None], 0.0)
    return np.concatenate([cmy, k[..., None]], axis=-1)


def readout(linear_rgb: ArrayLike) -> str:
    """The material panel's text for a linear colour: ``RGB 204 204 204 · CMYK 0 0 0 20 %``."""
    encoded = srgb_encode(linear_rgb)
    r, g, b = to_bytes(encoded).tolist()
    c, m, y, k = np.round(rgb_to_cmyk(encoded) * 100.0).astype(int).tolist()
    return f"RGB {r} {g} {b} · CMYK {c} {m} {y} {k} %"


def byte_cost(linear: ArrayLike, counted: ArrayLike | None = None, block: int = 1 << 18) -> tuple[float, float]:
    """What storing linear RGB (N, 3) in 8-bit sRGB costs: the share of the values of the
    ``counted`` rows (all when None) outside [0, 1], which are clipped, and the largest
    error of a value inside it, ``|decode(round(255·encode(v))/255) − v|``."""
    rows = np.asarray(linear, np.float32).reshape(-1, 3)
    counted = np.ones(len(rows), bool) if counted is None else np.asarray(counted, bool)
    total, clipped, worst = 0, 0, 0.0
    for start in range(0, len(rows), block):  # float64 temporaries a block at a time
        values = rows[start : start + block][counted[start : start + block]]
        total += values.size
        clipped += int(np.count_nonzero((values < 0.0) | (values > 1.0) | ~np.isfinite(values)))
        v = np.clip(np.nan_to_num(values), 0.0, 1.0).astype(np.float64)
        if v.size:
            worst = max(worst, float(np.abs(srgb_decode(np.round(srgb_encode(v) * 255.0) / 255.0) - v).max()))
    return (clipped / total if total else 0.0), worst
