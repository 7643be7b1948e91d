"""The Mach-band map (addon/shading/maps.py) against analytic Laplacians.

``mach_bands`` is ``|∇²I|`` of the luminance by the five-point stencil: zero wherever the
intensity is linear (inside a Gouraud triangle), ``|s2 − s1|`` on a column where the slope
along x jumps from ``s1`` to ``s2`` (a Gouraud edge), and counted only where a pixel and
its four neighbours are covered.
"""

import numpy as np

from addon.shading.maps import luminance, mach_bands

HEIGHT, WIDTH = 9, 12


def grey_tile(intensity, alpha=None):
    """(H, W, 4) float32 RGBA with R = G = B = ``intensity`` (so luminance = intensity)."""
    alpha = np.ones_like(intensity) if alpha is None else alpha
    return np.stack([intensity, intensity, intensity, alpha], axis=-1).astype(np.float32)


def test_grey_luminance_is_the_grey_value():
    # Rec. 709's weights sum to 1.
    values = np.linspace(0.0, 1.0, 11, dtype=np.float32)
    np.testing.assert_allclose(luminance(np.stack([values] * 3, axis=-1)), values, rtol=1e-6, atol=1e-7)


def test_a_linear_ramp_has_no_mach_bands():
    j, i = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    ramp = 0.1 + 0.05 * i + 0.03 * j  # I = a + b·x + c·y: ∇²I = 0
    bands, alpha = mach_bands(grey_tile(ramp))
    assert bands.shape == (HEIGHT, WIDTH)
    np.testing.assert_allclose(bands, 0.0, atol=1e-6)
    np.testing.assert_array_equal(alpha, 1.0)


def test_a_kink_shows_the_jump_in_slope_on_its_column():
    # I = 0.2 + s1·x left of column K, 0.2 + s1·K + s2·(x − K) right of it: along x the
    # second difference is s2 − s1 at K and zero elsewhere; along y it is zero.
    s1, s2, kink = 0.02, 0.07, 5
    j, i = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    intensity = np.where(i <= kink, 0.2 + s1 * i, 0.2 + s1 * kink + s2 * (i - kink))
    bands, _ = mach_bands(grey_tile(intensity))
    expected = np.zeros((HEIGHT, WIDTH))
    expected[1:-1, kink] = abs(s2 - s1)  # the border has no four neighbours
    np.testing.assert_allclose(bands, expected, atol=1e-6)
    # A ridge (slope +s, then −s) is the same size as a valley (−s, then +s): |∇²I|.
    ridge, _ = mach_bands(grey_tile(0.9 - intensity))
    np.testing.assert_allclose(ridge, expected, atol=1e-6)


def test_only_pixels_whose_four_neighbours_are_covered_count():
    s1, s2, kink = 0.0, 0.1, 6
    j, i = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    intensity = np.where(i <= kink, 0.3, 0.3 + s2 * (i - kink))
    alpha = np.ones((HEIGHT, WIDTH))
    alpha[4, kink - 1] = 0.0  # one uncovered pixel beside the kink
    bands, returned = mach_bands(grey_tile(intensity, alpha))
    expected = np.zeros((HEIGHT, WIDTH))
    expected[1:-1, kink] = abs(s2 - s1)
    expected[4, kink] = 0.0  # its neighbour on the kink no longer counts
    np.testing.assert_allclose(bands, expected, atol=1e-6)
    np.testing.assert_array_equal(returned, alpha)
