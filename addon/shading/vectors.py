"""Vector helpers.

Two layouts: row-major (N, 3), the public one (one row per vertex, face or sample, as
Blender's ``foreach_get`` gives), and channel-major (3, N), used inside the hot code:
there each component is a contiguous run of N numbers, which numpy processes 2–5× faster
than (N, 3) rows with their inner loop of three (measured at 100k and 1M rows).
A (3, N) array's ``.T`` is a (N, 3) view, so the layouts convert without copying.
"""

from __future__ import annotations

import numpy as np

from .mesh import FloatArray


def normalize(v: FloatArray) -> FloatArray:
    """Unit rows of a (N, 3) array (or one (3,) vector); a zero row stays zero, not NaN."""
    unit, _ = cm_unit(np.asarray(v, np.float64).T)
    return unit.T


def rows(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``a[index]`` along the first axis; ``np.take`` gathers 2–4× faster than fancy indexing."""
    return np.take(a, index, axis=0)


# --- channel-major (3, N) ---------------------------------------------------------------


def cm_dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot products of (3,) or (3, N) vectors."""
    if a.ndim == 1:
        return a @ b
    if b.ndim == 1:
        return b @ a
    return np.einsum("ij,ij->j", a, b)


def cm_cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross products of (3, N) vectors."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    np.subtract(a[1] * b[2], a[2] * b[1], out=out[0])
    np.subtract(a[2] * b[0], a[0] * b[2], out=out[1])
    np.subtract(a[0] * b[1], a[1] * b[0], out=out[2])
    return out


def cm_unit(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors and lengths of (3,) or (3, N) vectors; a zero vector stays zero."""
    length = np.sqrt(cm_dot(v, v)) if v.ndim == 1 else np.sqrt(np.einsum("ij,ij->j", v, v))
    return v / np.where(length > 0.0, length, 1.0), length


def cm_add(a: FloatArray, b: FloatArray) -> FloatArray:
    """Sum of (3,) and/or (3, N) vectors."""
    if a.ndim == b.ndim:
        return a + b
    return a[:, None] + b if a.ndim == 1 else a + b[:, None]


def cm_gather(points: FloatArray, index: np.ndarray) -> FloatArray:
    """Columns ``index`` of a (3, V) array: the fastest gather numpy has for it."""
    return np.take(points, index, axis=1)
