"""From Principled BSDF: ks, n and Os by the documented mapping (docs/theory.md), worked out by hand."""

import pytest

from addon.shading.materials import principled_specular


def test_the_default_principled_bsdf():
    # roughness 0.5: α = 0.25, n_H = 2/0.0625 − 2 = 30; IOR 1.5: F0 = (0.5/2.5)² = 0.04; ks = 0.04·38/8.
    blinn = principled_specular(0.5, 1.5, 0.5, specular_model="BLINN")
    assert blinn.shininess == pytest.approx(30.0)
    assert blinn.ks == pytest.approx(0.19)
    assert blinn.specular_color == (1.0, 1.0, 1.0)
    phong = principled_specular(0.5, 1.5, 0.5, specular_model="PHONG")
    assert phong.shininess == pytest.approx(7.5) and phong.ks == pytest.approx(0.19)


def test_rough_and_mirror_ends_are_clamped():
    rough = principled_specular(1.0, specular_model="BLINN")  # n_H = 2 − 2 = 0 → 1
    assert rough.shininess == 1.0 and rough.ks == pytest.approx(0.04 * 9 / 8)
    assert principled_specular(1.0, specular_model="PHONG").shininess == 1.0  # 1/4 → 1
    mirror = principled_specular(0.0, specular_model="BLINN")
    assert mirror.shininess == 10000.0 and mirror.ks == 1.0
    assert principled_specular(0.0, specular_model="PHONG").shininess == 10000.0  # its own clamp, not n_H's / 4


def test_specular_ior_level_tint_and_metallic():
    # Level 1 doubles F0; level 0 removes the highlight.
    assert principled_specular(0.5, 1.5, 1.0, specular_model="BLINN").ks == pytest.approx(0.38)
    none = principled_specular(0.5, 1.5, 0.0)
    assert none.ks == 0.0 and none.specular_color == (1.0, 1.0, 1.0)
    tinted = principled_specular(0.5, 1.5, 0.5, tint=(1.0, 0.5, 0.25), specular_model="BLINN")
    assert tinted.ks == pytest.approx(0.19) and tinted.specular_color == pytest.approx((1.0, 0.5, 0.25))
    # A metal reflects its Base Color: Os is its hue, ks its brightest channel, normalised.
    metal = principled_specular(0.7, metallic=1.0, base_color=(0.9, 0.6, 0.3), specular_model="BLINN")
    alpha = 0.49
    n_h = 2 / alpha**2 - 2
    assert metal.shininess == pytest.approx(n_h)
    assert metal.ks == pytest.approx(min(1.0, 0.9 * (n_h + 8) / 8))
    assert metal.specular_color == pytest.approx((1.0, 2 / 3, 1 / 3))
    half = principled_specular(0.5, 1.5, 0.5, metallic=0.5, base_color=(0.5, 0.5, 0.5), specular_model="BLINN")
    assert half.ks == 1.0  # (0.5·0.04 + 0.5·0.5)·38/8 = 1.28, clamped


def test_each_exponent_is_clamped_on_its_own_at_the_roughness_extremes():
    """PHONG's n was a quarter of the clamped n_H, so never above 2500 (roughness 0.1: 2500
    where the formula gives (2/0.01² − 2)/4 = 4999.5; a stranger's pass). At roughness 1,
    n_H = 2/1 − 2 = 0 clamps to 1, and ks normalises that lobe: 0.04·(1 + 8)/8 = 0.045."""
    sharp = principled_specular(0.1, specular_model="PHONG")
    assert sharp.shininess == pytest.approx(4999.5)
    assert principled_specular(0.1, specular_model="BLINN").shininess == 10000.0
    rough = principled_specular(1.0, specular_model="BLINN")
    assert rough.shininess == 1.0 and abs(rough.ks - 0.04 * 9 / 8) < 1e-12
