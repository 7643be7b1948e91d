"""Od from a texture below 0 (a wide-gamut texture in Blender's Rec.709 working space) is
0, clamped after interpolation as Cycles' Principled BSDF takes its Base Color (spec,
"Illumination"; measured against Cycles in tests/integration/test_cycles.py)."""

import numpy as np

from addon.shading.texture import Texture, sample


def test_negative_components_are_clamped_after_interpolating_not_before():
    # Two texels in a row: (−0.6, 0.2, 1.0) and (0.2, −0.2, 0.4); between their centres
    # Linear gives the mean, (−0.2, 0.0, 0.7), whose R is then clamped: (0, 0, 0.7).
    # Clamping the texels first would give ((0 + 0.2)/2, (0.2 + 0)/2, 0.7) = (0.1, 0.1, 0.7).
    pixels = np.array([[[-0.6, 0.2, 1.0, 1.0], [0.2, -0.2, 0.4, 1.0]]], np.float32)
    tex = Texture(pixels, interpolation="Linear", extension="EXTEND")
    got = sample(tex, [(0.25, 0.5), (0.5, 0.5), (0.75, 0.5)])
    np.testing.assert_allclose(got, [[0.0, 0.2, 1.0], [0.0, 0.0, 0.7], [0.2, 0.0, 0.4]], atol=1e-7)


def test_udim_tiles_are_clamped_too():
    tile = np.full((1, 1, 4), -0.5, np.float32)
    tile[..., 1] = 0.25
    tex = Texture(tiles={1001: tile, 1002: tile}, interpolation="Closest")
    np.testing.assert_allclose(sample(tex, [(0.5, 0.5), (1.5, 0.5)]), [[0.0, 0.25, 0.0]] * 2, atol=1e-7)
