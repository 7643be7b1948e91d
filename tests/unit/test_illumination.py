"""The illumination equation against analytic values (spec, "Illumination")."""

import math

import numpy as np
import pytest

from addon.shading.illumination import (
    Light,
    Lighting,
    SurfaceSamples,
    Viewer,
    attenuation,
    illuminate,
    spot_factor,
)
from addon.shading.materials import Material, Materials
from addon.shading.vectors import normalize

rng = np.random.default_rng(7)


def lighting(*lights, material=Material(), viewer=Viewer(position=(0, 0, 10)), **kw):
    """A lighting and the one-row material table its samples use."""
    return Lighting(lights=tuple(lights), viewer=viewer, **kw), Materials.from_list([material])


def unit_vectors(n):
    return normalize(rng.normal(size=(n, 3)))


def one(points, normals, light_setup):
    """Every sample lit with row 0 of the setup's table."""
    setup, table = light_setup
    points = np.atleast_2d(points).astype(float)
    normals = np.atleast_2d(normals).astype(float)
    return illuminate(SurfaceSamples(points, normals), table.at(np.zeros(len(points), int)), setup)


LAMBERT = Material(ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1))


def test_sphere_under_a_sun_obeys_lamberts_cosine_law():
    normals = unit_vectors(2000)
    sun = normalize(np.array([[0.3, -0.5, 0.8]]))[0]
    points = normals * 2.0  # a sphere of radius 2: position plays no part under a sun
    colors = one(points, normals, lighting(Light("SUN", axis=tuple(sun)), material=LAMBERT))
    expected = np.maximum(normals @ sun, 0.0)
    np.testing.assert_allclose(colors, np.repeat(expected[:, None], 3, axis=1), atol=1e-6)
    assert colors.dtype == np.float32


def test_ambient_only_without_lights_is_ka_od_ia():
    material = Material(ka=0.25, diffuse_color=(0.2, 0.4, 0.8))
    setup = lighting(material=material, ambient=(1.0, 0.5, 0.25))
    colors = one(np.zeros((4, 3)), unit_vectors(4), setup)
    np.testing.assert_allclose(colors, np.tile([0.25 * 0.2 * 1.0, 0.25 * 0.4 * 0.5, 0.25 * 0.8 * 0.25], (4, 1)), rtol=1e-6)


def test_notes_worked_formula_diffuse_plus_ambient():
    # I = kd·Ip·(N·L) + ka·Ia with kd 0.8, Ip 1, 60° between N and L, ka 0.2, Ia 1.
    material = Material(ka=0.2, kd=0.8, ks=0.0, diffuse_color=(1, 1, 1))
    axis = (math.sin(math.radians(60)), 0.0, math.cos(math.radians(60)))
    colors = one([0, 0, 0], [0, 0, 1], lighting(Light("SUN", axis=axis), material=material))
    assert colors[0, 0] == pytest.approx(0.8 * 0.5 + 0.2, abs=1e-6)


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_highlight_peaks_at_the_mirror_direction(model):
    material = Material(ka=0, kd=0, ks=1, shininess=50, specular_model=model)
    normal = np.array([0.0, 0.0, 1.0])
    light_dir = normalize(np.array([[1.0, 0.0, 1.0]]))[0]
    mirror = 2 * (normal @ light_dir) * normal - light_dir
    angles = np.radians(np.linspace(-40, 40, 161))
    # Viewers on a circle through the mirror direction, at distance 1000 (nearly parallel V).
    views = np.stack([np.sin(angles - math.radians(45)), np.zeros_like(angles), np.cos(angles - math.radians(45))], 1)
    values = []
    for view in views:
        setup = lighting(Light("SUN", axis=tuple(light_dir)), material=material, viewer=Viewer(direction=tuple(view)))
        values.append(one([0, 0, 0], normal, setup)[0, 0])
    values = np.array(values)
    peak = views[int(np.argmax(values))]
    assert np.degrees(np.arccos(np.clip(peak @ mirror, -1, 1))) < 0.5 + 1e-9
    assert values.max() == pytest.approx(1.0, abs=1e-6)
    assert values[0] < 0.05 and values[-1] < 0.05


def test_phong_specular_is_cos_alpha_to_the_n():
    material = Material(ka=0, kd=0, ks=0.5, shininess=8, specular_color=(1, 0.5, 0.25))
    light_dir = (0.0, 0.0, 1.0)  # R = N = +Z
    alpha = math.radians(20)
    view = (math.sin(alpha), 0.0, math.cos(alpha))
    setup = lighting(Light("SUN", axis=light_dir, color=(2, 2, 2)), material=material, viewer=Viewer(direction=view))
    colors = one([0, 0, 0], [0, 0, 1], setup)
    expected = 2 * 0.5 * math.cos(alpha) ** 8 * np.array([1, 0.5, 0.25])
    np.testing.assert_allclose(colors[0], expected, rtol=1e-6)


def test_blinn_uses_the_half_vector():
    material = Material(ka=0, kd=0, ks=1, shininess=10, specular_model="BLINN")
    light_dir = normalize(np.array([[0.0, 0.6, 0.8]]))[0]
    view = normalize(np.array([[0.5, 0.0, 0.866]]))[0]
    half = normalize((light_dir + view)[None])[0]
    setup = lighting(Light("SUN", axis=tuple(light_dir)), material=material, viewer=Viewer(direction=tuple(view)))
    colors = one([0, 0, 0], [0, 0, 1], setup)
    assert colors[0, 0] == pytest.approx(half[2] ** 10, rel=1e-6)


def test_no_specular_where_the_light_is_behind_the_surface():
    material = Material(ka=0, kd=1, ks=1, shininess=1)
    # L below the surface; V placed so that R·V would be positive.
    setup = lighting(Light("SUN", axis=(0.0, 0.0, -1.0)), material=material, viewer=Viewer(direction=(0.0, 0.0, -1.0)))
    assert np.all(one([0, 0, 0], [0, 0, 1], setup) == 0.0)


def test_attenuation_limits():
    d = np.array([0.0, 0.5, 1.0, 2.0, 1e6])
    np.testing.assert_allclose(attenuation(d, (1, 0, 0)), 1.0)
    np.testing.assert_allclose(attenuation(d, (0, 0, 1))[2:], [1.0, 0.25, 1e-12])
    assert attenuation(np.array([0.0]), (0, 0, 1))[0] == 1.0  # min(1, 1/0) without a warning
    np.testing.assert_allclose(attenuation(d, (0.5, 0, 0)), 1.0)  # min(1, 2)
    np.testing.assert_allclose(attenuation(d, (1, 1, 0)), np.minimum(1, 1 / (1 + d)))
    np.testing.assert_allclose(attenuation(d, (0, 0, 0)), 1.0)


def test_point_light_attenuates_with_distance_and_sun_does_not():
    material = Material(ka=0, kd=1, ks=0, diffuse_color=(1, 1, 1))
    points = np.array([[0, 0, 0], [0, 0, -3.0]])
    normals = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    point = lighting(Light("POINT", position=(0, 0, 1)), material=material, attenuation=(0, 0, 1))
    np.testing.assert_allclose(one(points, normals, point)[:, 0], [1.0, 1 / 16])
    sun = lighting(Light("SUN", axis=(0, 0, 1)), material=material, attenuation=(0, 0, 1))
    np.testing.assert_allclose(one(points, normals, sun)[:, 0], [1.0, 1.0])


def test_coloured_light_and_material_multiply_per_channel_and_lights_add():
    material = Material(ka=0, kd=1, ks=0, diffuse_color=(0.5, 1.0, 0.25))
    setup = lighting(
        Light("SUN", axis=(0, 0, 1), color=(1, 0, 0)), Light("SUN", axis=(0, 0, 1), color=(0, 2, 4)), material=material
    )
    np.testing.assert_allclose(one([0, 0, 0], [0, 0, 1], setup)[0], [0.5, 2.0, 1.0])


def test_spot_cone_and_blend():
    spot = Light("SPOT", position=(0, 0, 0), axis=(0, 0, 1), spot_size=math.radians(60), spot_blend=0.5)
    # Points below the spot (it points along -Z) at angles from its axis.
    angles = np.radians([0, 10, 20, 29, 31, 60])
    points = np.stack([np.sin(angles), np.zeros(6), -np.cos(angles)], 1)
    to_light = normalize(-points)
    s = spot_factor(to_light, spot)
    assert s[0] == 1.0 and s[-1] == 0.0 and s[4] == 0.0
    assert np.all(np.diff(s) <= 0)
    c0 = math.cos(math.radians(30))
    t = (math.cos(math.radians(29)) - c0) / ((1 - c0) * 0.5)
    assert s[3] == pytest.approx(t * t * (3 - 2 * t))
    hard = Light("SPOT", axis=(0, 0, 1), spot_size=math.radians(60), spot_blend=0.0)
    np.testing.assert_array_equal(spot_factor(to_light, hard), [1, 1, 1, 1, 0, 0])


def test_orthographic_viewer_uses_the_camera_axis_everywhere():
    material = Material(ka=0, kd=0, ks=1, shininess=4)
    setup = lighting(Light("SUN", axis=(0, 0, 1)), material=material, viewer=Viewer(direction=(0, 0, 1)))
    points = rng.normal(size=(10, 3)) * 100
    np.testing.assert_allclose(one(points, np.tile([0, 0, 1.0], (10, 1)), setup), 1.0, rtol=1e-6)


def test_each_sample_takes_its_own_material_row():
    materials = Materials.from_list([Material(ka=1, kd=0, ks=0, diffuse_color=(1, 0, 0)), Material(ka=1, kd=0, ks=0, diffuse_color=(0, 1, 0))])
    colors = illuminate(SurfaceSamples(np.zeros((3, 3)), np.zeros((3, 3))), materials.at(np.array([1, 0, 1])), Lighting())
    np.testing.assert_array_equal(colors, [[0, 1, 0], [1, 0, 0], [0, 1, 0]])


def test_degenerate_inputs_give_no_nan():
    material = Material(ks=1, specular_model="BLINN")
    setup = lighting(Light("POINT", position=(0, 0, 0)), Light("SUN", axis=(0, 0, 1)), material=material, viewer=Viewer(position=(0, 0, 0)))
    colors = one([[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [0, 0, 1]], setup)
    assert np.all(np.isfinite(colors))


def test_specular_without_a_viewer_is_refused():
    setup = Lighting(lights=(Light("SUN"),))
    sample = SurfaceSamples(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
    with pytest.raises(ValueError, match="viewer"):
        illuminate(sample, Materials.from_list([Material(ks=0.5)]).at(np.zeros(1, int)), setup)
    no_spec = Materials.from_list([Material(ks=0.0)])
    assert np.all(np.isfinite(illuminate(sample, no_spec.at(np.zeros(1, int)), setup)))


def test_chunking_gives_the_same_result_as_one_pass(monkeypatch):
    import addon.shading.illumination as module

    normals = unit_vectors(1000)
    points = rng.normal(size=(1000, 3))
    setup = lighting(Light("POINT", position=(1, 2, 3)), Light("SUN", axis=(0, 1, 1)), attenuation=(1, 0.1, 0.01))
    whole = one(points, normals, setup)
    monkeypatch.setattr(module, "CHUNK", 7)
    np.testing.assert_array_equal(one(points, normals, setup), whole)
