"""The CMYK tolerance the export tests use, derived from the spec's formula alone.

OpenImageIO converts 8-bit RGB to 8-bit inks (tests/integration/test_export.py). Against
the formula of the unquantised colour, quantising RGB to 8 bits moves K by at most half a
step and C, M, Y by at most ``1/m`` steps (``C = 1 − R/m``, m the quantised max(R, G, B));
rounding the inks adds half a step. Near black no fixed tolerance holds.
"""

import numpy as np

from addon.shading.color import rgb_to_cmyk
from geometry import cmyk_to_rgb

STEPS = 255.0


def quantised(rgb):
    return np.round(rgb * STEPS) / STEPS


def test_quantising_rgb_moves_the_inks_by_at_most_one_over_m_steps():
    rgb = np.random.default_rng(11).random((200_000, 3)) ** 3
    q = quantised(rgb)
    m = q.max(axis=-1)
    keep = m > 0
    moved = np.abs(rgb_to_cmyk(q[keep]) - rgb_to_cmyk(rgb[keep])) * STEPS
    assert moved[:, 3].max() <= 0.5 + 1e-9
    ratio = moved[:, :3].max(axis=-1) * m[keep]
    assert ratio.max() <= 1.0 + 1e-9
    assert ratio.max() > 0.95, "the bound is nearly reached"


def test_near_black_the_inks_can_be_anything():
    """(1.4, 0.4, 0) / 255 quantises to (1, 0, 0) / 255: M jumps from 71 % to 100 %."""
    rgb = np.array([1.4, 0.4, 0.0]) / STEPS
    exact, from_bytes = rgb_to_cmyk(rgb), rgb_to_cmyk(quantised(rgb))
    assert abs(from_bytes[1] - exact[1]) * STEPS > 70
    # ... while the colour they print moves by less than a step.
    assert np.abs(cmyk_to_rgb(from_bytes) - rgb).max() * STEPS < 1.0


def test_the_printed_colour_of_rounded_inks_is_within_half_a_step_of_the_8_bit_colour():
    values = np.arange(256) / STEPS
    rgb = np.stack(np.meshgrid(values, values, values, indexing="ij"), axis=-1).reshape(-1, 3)[::7]
    inks = np.round(rgb_to_cmyk(rgb) * STEPS) / STEPS
    assert np.abs(cmyk_to_rgb(inks) - rgb).max() * STEPS <= 0.5 + 1e-9
