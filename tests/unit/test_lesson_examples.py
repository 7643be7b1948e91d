"""docs/theory.md's worked examples 2–4, checked against the add-on's numpy core.

The triangle: the octahedron's face P0 = (1, 0, 0), P1 = (0, 1, 0), P2 = (0, 0, 1), whose
face-averaged vertex normals are the vertices themselves; a sun along L = (2, 1, 2)/3, an
orthographic viewer with V = L; the lesson's example material. The numbers are the doc's,
as literals: if the add-on or the doc changes, this test says which one to fix.
"""

import math

import numpy as np
import pytest

from addon.shading.taylor import evaluate
from geometry import taylor_coefficients

L = np.array([2.0, 1.0, 2.0]) / 3.0
FIRST = np.eye(3)  # N0, N1, N2 of the face P0 P1 P2
SECOND = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # the neighbour across P0 P2
ROOT3 = math.sqrt(3.0)

# As written in docs/theory.md, worked examples 3 and 4 (T0..T5 in the add-on's row order).
FIRST_T = (5 * ROOT3 / 9, 0.0, -ROOT3 / 3, -5 * ROOT3 / 3, -5 * ROOT3 / 3, -5 * ROOT3 / 3)
FIRST_T_DECIMALS = (0.962250, 0.0, -0.577350, -2.886751, -2.886751, -2.886751)
SECOND_T = (ROOT3 / 3, -ROOT3, 0.0, -ROOT3, -ROOT3, -ROOT3)
AT_P = 0.950222  # the first patch's N̂·L at P, b = (½, ¼, ¼); exactly 79√3/144
EXACT_AT_P = 0.952579  # Phong's, 7/(3√6)
AT_M_FIRST, AT_M_SECOND, EXACT_AT_M = 0.914138, 1.010363, 0.942809  # the shared edge's midpoint


def coefficients(normals: np.ndarray) -> np.ndarray:
    """The add-on's T0..T5 of N̂·L for one triangle, expanded about its centroid as the add-on
    does (A = N1 − N0, B = N2 − N0, C = the centroid's normal)."""
    n0, n1, n2 = normals
    return taylor_coefficients((n1 - n0)[None], (n2 - n0)[None], normals.mean(axis=0)[None], L)[:, 0]


def at(normals: np.ndarray, bary) -> float:
    """The polynomial's value at barycentric weights ``bary``: x = b1 − ⅓, y = b2 − ⅓."""
    value = evaluate(coefficients(normals)[:, None], np.array([bary[1] - 1 / 3]), np.array([bary[2] - 1 / 3]))
    return float(value[0])


def exact(normals: np.ndarray, bary) -> float:
    """Phong's N̂·L: the interpolated normal, renormalised."""
    normal = np.asarray(bary) @ normals
    return float(normal @ L / np.linalg.norm(normal))


def test_the_first_patchs_coefficients_are_the_docs():
    np.testing.assert_allclose(coefficients(FIRST), FIRST_T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(coefficients(FIRST), FIRST_T_DECIMALS, rtol=0, atol=5e-7)


def test_at_p_the_polynomial_is_a_little_below_phong():
    p = (0.5, 0.25, 0.25)
    assert at(FIRST, p) == pytest.approx(79 * ROOT3 / 144, abs=1e-12)
    assert at(FIRST, p) == pytest.approx(AT_P, abs=5e-7)
    assert exact(FIRST, p) == pytest.approx(EXACT_AT_P, abs=5e-7)
    assert exact(FIRST, p) == pytest.approx(7 / (3 * math.sqrt(6)), abs=1e-12)


def test_the_neighbouring_patch_has_coefficients_of_its_own():
    np.testing.assert_allclose(coefficients(SECOND), SECOND_T, rtol=0, atol=1e-12)
    assert not np.allclose(coefficients(SECOND), coefficients(FIRST))


def test_the_patches_disagree_on_their_shared_edge_where_phong_has_one_value():
    first, second = (0.5, 0.0, 0.5), (0.5, 0.5, 0.0)  # the midpoint of P0 P2 in each triangle's corner order
    assert exact(FIRST, first) == pytest.approx(EXACT_AT_M, abs=5e-7)
    assert exact(SECOND, second) == pytest.approx(exact(FIRST, first), abs=1e-12)
    assert at(FIRST, first) == pytest.approx(AT_M_FIRST, abs=5e-7)
    assert at(FIRST, first) == pytest.approx(19 * ROOT3 / 36, abs=1e-12)
    assert at(SECOND, second) == pytest.approx(AT_M_SECOND, abs=5e-7)
    assert at(SECOND, second) == pytest.approx(7 * ROOT3 / 12, abs=1e-12)


def test_gouraud_at_p_is_the_unnormalised_normals_cosine():
    """Example 2's diffuse point: interpolating the corners' N·L gives N·L of the interpolated,
    unnormalised normal, 7/12, which is Phong's 0.952579 times the normal's length 0.612372."""
    p = np.array([0.5, 0.25, 0.25])
    gouraud = float(p @ (FIRST @ L))
    assert gouraud == pytest.approx(7 / 12, abs=1e-12)
    assert gouraud == pytest.approx(EXACT_AT_P * 0.612372, abs=1e-6)
