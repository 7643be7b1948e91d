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


def column_bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each column's least and greatest value of (N, K) ``a``: ``a.min(axis=0)`` and
    ``a.max(axis=0)``, column by column. numpy reduces a short axis of C-ordered rows one
    row at a time: 14 ms for the min of 391,680 UV pairs against 0.2 for a column slice's."""
    return (np.array([a[:, k].min() for k in range(a.shape[1])]), np.array([a[:, k].max() for k in range(a.shape[1])]))


# --- channel-major (3, N) ---------------------------------------------------------------


# No threaded BLAS in the hot code: numpy's ``@`` on a (3,) or (3, 3) by (3, N) product hands
# it to OpenBLAS, which splits a large one over its own threads and leaves them spinning for
# milliseconds after the call, on the cores the bake's next passes need. Measured in Blender
# (bpy 5.0.1, 2 cores): a 100k-vertex bake's normal pass took 26–30 ms after such a product
# against 12–15 ms without (13–16 ms with OPENBLAS_NUM_THREADS=1), the process burning two
# cores for one core's work. Dot products go through ``einsum`` (its own loop, on the calling
# thread); matrix products through BLAS in column blocks small enough that OpenBLAS runs
# them on the calling thread (M·N·K ≤ 65536·4, its gemm threshold): 2.2 ms at 1M columns
# of a 3×3 product against 6.3 for einsum and 1.4 for one threaded call. (A 1×3 product is
# a gemv, threaded from a few thousand columns: dot products are einsum's, 1.9 ms at 1M.)
GEMM_SINGLE_THREAD = 65536 * 4


def cm_dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot products of (3,) or (3, N) vectors."""
    if a.ndim == 1 and b.ndim == 1:
        return np.dot(a, b)  # two 3-vectors: no threads for OpenBLAS to start
    if a.ndim == 1:
        return np.einsum("i,in->n", a, b)
    if b.ndim == 1:
        return np.einsum("i,in->n", b, a)
    return np.einsum("ij,ij->j", a, b)


def cm_matvec(m: FloatArray, v: FloatArray) -> FloatArray:
    """``m·v`` for a small (k, j) matrix and (j, N) columns (or one (j,) vector): (k, N) or
    (k,), in column blocks OpenBLAS runs on the calling thread (see above)."""
    m = np.asarray(m)
    if v.ndim == 1 or m.ndim != 2 or not m.size:
        return m @ v  # one vector, or nothing to multiply: no threads either way
    if m.shape[0] == 1:  # numpy hands a one-row product to gemv, threaded at any block size
        return np.einsum("ij,jn->in", m, v)
    columns = max(GEMM_SINGLE_THREAD // m.size, 1)  # M·N·K ≤ the threshold for any shape
    out = np.empty((m.shape[0], v.shape[1]), np.result_type(m, v))
    for start in range(0, v.shape[1], columns):
        part = slice(start, start + columns)
        # A block made contiguous first: numpy's matmul takes a slow loop of its own for a
        # (3, n) block of a transposed (n, 3) array (1M columns: 7.6 ms against 2.5).
        np.matmul(m, np.ascontiguousarray(v[:, part]), out=out[:, part])
    return out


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


# Gathering per-triangle rows for a chunk of samples: where consecutive samples share a
# triangle (the raster emits each triangle's texels together), ``np.repeat`` of one column
# per run beats ``np.take`` per sample only once runs are long. Measured on 18 rows of a
# 195,840-column table, 2^17 samples (ns a row and sample, numpy 1.26): runs of 1–3 take 1.9,
# repeat 8.2; of 3–8 (the bench sphere at 1024²: 5.3) 1.7 against 4.0; of 20–40 1.65 against
# 1.47; of 60–110 (4096²: 85) 1.6 against 1.4. (An earlier machine measured repeat ahead
# from runs of 3: the threshold is where both were measured to be close.)
MIN_MEAN_RUN = 24.0


def gather_columns(table: FloatArray, index: np.ndarray) -> FloatArray:
    """``table[:, index]`` for a (K, T) per-triangle table and a chunk's samples' triangles:
    by runs of one triangle when they are long (:data:`MIN_MEAN_RUN`), else one ``take``.

    Indices are checked by the callers, so ``mode="clip"`` skips numpy's per-call bounds
    error handling (1.5x faster for scattered samples, measured)."""
    if not len(table):
        return table[:, :0]
    change = np.flatnonzero(index[1:] != index[:-1]) + 1
    if (len(change) + 1) * MIN_MEAN_RUN <= len(index):
        starts = np.concatenate(([0], change))
        counts = np.diff(starts, append=len(index))
        return np.repeat(np.take(table, index[starts], axis=1, mode="clip"), counts, axis=1)
    return np.take(table, index, axis=1, mode="clip")
