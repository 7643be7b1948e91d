"""The channel-major vector helpers: the products the hot code takes instead of numpy's ``@``."""

import numpy as np
import pytest

from addon.shading import vectors
from addon.shading.vectors import cm_dot, cm_matvec


@pytest.mark.parametrize("rows", [1, 2, 3, 6])
@pytest.mark.parametrize("columns", [0, 5, 70_000])
def test_matrix_products_in_blocks_are_the_product(rows, columns):
    rng = np.random.default_rng(rows)
    m, v = rng.normal(size=(rows, 3)), rng.normal(size=(3, columns))
    np.testing.assert_allclose(cm_matvec(m, v), m @ v, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(cm_matvec(m, v[:, 0] if columns else np.ones(3)), m @ (v[:, 0] if columns else np.ones(3)))


def test_blocks_stay_below_openblas_threading_threshold():
    """OpenBLAS runs a gemm on its own threads above M·N·K = 65536·4 (interface/gemm.c) and
    leaves them spinning afterwards: each block of a 3×3 product must stay under it."""
    m, v = np.eye(3), np.zeros((3, 100_000))
    calls = []
    real = np.matmul

    def spy(a, b, out=None):
        calls.append(a.shape[0] * a.shape[1] * b.shape[1])
        return real(a, b, out=out)

    np.matmul, restore = spy, np.matmul
    try:
        cm_matvec(m, v)
    finally:
        np.matmul = restore
    assert calls and max(calls) <= vectors.GEMM_SINGLE_THREAD and sum(calls) == 9 * 100_000
    calls.clear()
    np.matmul = spy  # a wide matrix (fast Phong's weights with many lights): blocks still under it
    try:
        cm_matvec(np.ones((3, 128)), np.zeros((128, 5000)))
    finally:
        np.matmul = restore
    assert calls and max(calls) <= vectors.GEMM_SINGLE_THREAD


def test_degenerate_shapes_multiply_as_numpy_does():
    assert cm_matvec(np.zeros((3, 0)), np.zeros((0, 7))).shape == (3, 7)
    np.testing.assert_array_equal(cm_matvec(np.ones(3), np.ones((3, 4))), [3.0, 3.0, 3.0, 3.0])


def test_dot_products_of_constant_and_per_column_vectors():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=3), rng.normal(size=(3, 1000))
    np.testing.assert_allclose(cm_dot(a, b), a @ b, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(cm_dot(b, a), a @ b, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(cm_dot(b, b), (b * b).sum(0), rtol=1e-14, atol=1e-14)
    assert cm_dot(a, a) == pytest.approx(a @ a)


@pytest.mark.parametrize("columns", [2, 3])
def test_column_bounds_are_the_columns_least_and_greatest(columns):
    rng = np.random.default_rng(7)
    a = rng.normal(size=(1001, columns)).astype(np.float32)
    a[17, columns - 1] = -9.0  # each extreme in a different row
    a[400, 0] = 11.0
    low, high = vectors.column_bounds(a)
    np.testing.assert_array_equal(low, a.min(axis=0))
    np.testing.assert_array_equal(high, a.max(axis=0))
    assert low[columns - 1] == -9.0 and high[0] == 11.0
