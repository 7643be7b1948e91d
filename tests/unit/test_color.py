"""sRGB and CMYK conversions (spec, "Colour models")."""

import numpy as np
import pytest

from addon.shading.color import opaque_rgba, readout, rgb_to_cmyk, srgb_decode, srgb_encode, to_bytes
from geometry import cmyk_to_rgb


def test_srgb_known_values_and_round_trip():
    # Worked out by hand from IEC 61966-2-1: 12.92·x up to 0.0031308, else 1.055·x^(1/2.4) − 0.055.
    linear = [0.0, 0.001, 0.0031308, 0.18, 0.5, 1.0]
    encoded = [0.0, 0.01292, 0.040449936, 0.4613561295, 0.7353569831, 1.0]
    np.testing.assert_allclose(srgb_encode(linear), encoded, rtol=1e-9, atol=1e-12)
    # And back: v/12.92 up to 0.04045, else ((v + 0.055)/1.055)^2.4.
    np.testing.assert_allclose(
        srgb_decode([0.04045, 0.5, 128 / 255, 1.0]), [0.003130804954, 0.2140411405, 0.2158605001, 1.0], rtol=1e-9
    )
    values = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(srgb_decode(srgb_encode(values)), values, atol=1e-12)
    np.testing.assert_allclose(srgb_encode([-1.0, 2.0]), [0.0, 1.0], atol=1e-15)


def test_bytes_round_to_nearest():
    assert to_bytes([0.0, 0.5, 1.0, 1.5]).tolist() == [0, 128, 255, 255]


@pytest.mark.parametrize(
    "rgb, cmyk",
    [
        ((1, 0, 0), (0, 1, 1, 0)),
        ((0, 0, 0), (0, 0, 0, 1)),
        ((1, 1, 1), (0, 0, 0, 0)),
        ((0.5, 0.25, 0.0), (0, 0.5, 1, 0.5)),
    ],
)
def test_cmyk_formula(rgb, cmyk):
    np.testing.assert_allclose(rgb_to_cmyk(rgb), cmyk, atol=1e-12)


def test_cmyk_round_trip():
    rgb = np.random.default_rng(1).random((500, 3))
    np.testing.assert_allclose(cmyk_to_rgb(rgb_to_cmyk(rgb)), rgb, atol=1e-12)


def test_panel_readout():
    assert readout((0.8, 0.8, 0.8)) == "RGB 231 231 231 · CMYK 0 0 0 9 %"
    assert readout((1.0, 0.0, 0.0)) == "RGB 255 0 0 · CMYK 0 100 100 0 %"


def test_byte_cost_counts_the_clipped_values_and_the_largest_quantisation_error():
    from addon.shading.color import byte_cost

    # Clipped: two of the six values of the counted rows lie outside [0, 1]; the third row is not counted.
    share, _ = byte_cost(np.array([[1.5, 0.5, 0.25], [-0.1, 0.0, 1.0], [9.0, 9.0, 9.0]]), np.array([True, True, False]))
    assert share == 2 / 6
    # Rounding to the nearest code in sRGB's encoded space lands within half a code of the
    # value there; in linear terms the error is about half of the widest step between two
    # neighbouring codes decoded (at the top, 254/255 to 1), never a whole step.
    v = np.linspace(0, 1, 100001)
    _, worst = byte_cost(np.stack([v, v, v], axis=1))
    codes = np.arange(256) / 255.0
    decoded = np.where(codes <= 0.04045, codes / 12.92, ((codes + 0.055) / 1.055) ** 2.4)
    widest = np.diff(decoded).max()
    assert 0.45 * widest <= worst <= 0.51 * widest


def test_opaque_rgba_is_the_colours_with_alpha_one():
    rgb = np.random.default_rng(5).random((1001, 3)).astype(np.float32)
    rgba = opaque_rgba(rgb)
    assert rgba.dtype == np.float32 and rgba.shape == (1001, 4)
    np.testing.assert_array_equal(rgba[:, :3], rgb)
    np.testing.assert_array_equal(rgba[:, 3], 1.0)
    np.testing.assert_array_equal(opaque_rgba(rgb.astype(np.float64)[::2]), rgba[::2])  # any layout, any float
    assert opaque_rgba(np.zeros((0, 3))).shape == (0, 4)
