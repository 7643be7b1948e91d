"""Fast Phong's error bound (spec, "Fast Phong is error-bounded"; taylor_error.py).

The bound is checked against the true difference between fast Phong's polynomials (every
triangle shaded by them, no fallback) and exact Phong, sampled densely on random triangles
under random lights, viewers and materials: it must never be below it. It must also be
zero where fast Phong is exact and small where the normals hardly spread, or every
triangle would fall back and fast Phong would be Phong at a higher price.
"""

import math

import numpy as np
import pytest

from addon.shading.illumination import Light, Lighting, Viewer
from addon.shading.materials import Material, Materials
from addon.shading.models import MODELS, Surface
from addon.shading.specular import SPECULAR_IDS, SpecularModel
from addon.shading.taylor_error import FAST_PHONG_TOLERANCE, TAYLOR_REMAINDER, normal_spread
from geometry import cone, mesh_of, unit
from registries import register_specular_model
from registry_checks import barycentric_samples, bounds_of, check_bound_holds, random_scene, true_errors


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("spread", [0.02, 0.2, 0.8, 2.5])
def test_the_bound_is_never_below_the_true_error(seed, spread):
    gen = np.random.default_rng(1000 * seed + int(spread * 100))
    scene = random_scene(gen, 300, spread)
    bound = bounds_of(*scene)
    error, largest = true_errors(*scene, barycentric_samples(40, gen))
    # Both models end in float32: allow its rounding of the largest value, nothing more.
    slack = 4e-7 * max(largest, 1.0)
    assert np.all(error <= bound + slack), (
        f"bound below the true error on {np.count_nonzero(error > bound + slack)} triangles; worst "
        f"{(error - bound).max():.3g} (error {error[np.argmax(error - bound)]:.3g})"
    )


def test_the_bound_is_zero_where_fast_phong_is_exact():
    # Equal corner normals, a sun and an orthographic camera: nothing varies on a triangle.
    gen = np.random.default_rng(7)
    normals = np.repeat(unit(gen.normal(size=(200, 1, 3))), 3, axis=1)
    positions = gen.normal(size=(200, 3, 3))
    lighting = Lighting(
        lights=(Light("SUN", axis=tuple(unit(gen.normal(size=3)))),),
        viewer=Viewer(direction=tuple(unit(gen.normal(size=3)))),
    )
    materials = Materials.from_list([Material(shininess=80.0)])
    material = np.zeros(200, np.int64)
    assert np.all(bounds_of(normals, positions, material, materials, lighting) < 1e-12)  # rounding of C


def test_the_polynomial_term_is_the_cube_of_the_spread():
    # Normals 2w' apart on a great circle: w = max|Dₖ|/min|N| is known in closed form. Under a
    # sun along the centroid's normal, with an orthographic camera and no specular term,
    # nothing but the polynomial moves on the triangle: the bound is Il·kd·Od·w³/√2, the
    # Taylor remainder alone (largest channel), and every other part of it is zero.
    half = 0.1
    n = np.array([[math.sin(-half), 0, math.cos(half)], [math.sin(half), 0, math.cos(half)], [0, 0, 1.0]])
    n = unit(n)
    w, unit_c = normal_spread(*(n[k][:, None] for k in range(3)))
    c = n.mean(0)
    spread = max(np.linalg.norm(n[k] - c) for k in range(3))
    lowest = min(float(c @ (n[k] - c)) for k in range(3))
    r_min = max(np.linalg.norm(c) - spread, math.sqrt(c @ c + 2 * min(lowest, 0.0)))
    assert w[0] == pytest.approx(spread / r_min, rel=1e-12)
    np.testing.assert_allclose(unit_c[:, 0], c / np.linalg.norm(c), atol=1e-15)
    assert TAYLOR_REMAINDER == pytest.approx(1 / math.sqrt(2), rel=1e-15)
    lighting = Lighting(lights=(Light("SUN", color=(1.0, 2.0, 0.5), axis=tuple(unit_c[:, 0])),),
                        viewer=Viewer(direction=(0.0, 0.0, 1.0)))
    materials = Materials.from_list([Material(ka=0.3, kd=0.5, ks=0.0, diffuse_color=(0.2, 0.8, 0.4))])
    positions = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    bound = bounds_of(n[None], positions, np.zeros(1, np.int64), materials, lighting)
    remainder = spread / r_min
    assert bound[0] == pytest.approx(2.0 * 0.5 * 0.8 * remainder**3 / math.sqrt(2), rel=1e-12)


def test_the_default_tolerance_is_one_step_of_an_8_bit_channel():
    assert FAST_PHONG_TOLERANCE == 1 / 255  # the spec's default


@pytest.mark.parametrize("model_id", SPECULAR_IDS)
@pytest.mark.parametrize("seed", range(3))
def test_each_specular_models_bound_holds_on_its_own(model_id, seed):
    # Every registered model, materials of it alone (registry_checks.check_bound_holds).
    check_bound_holds(model_id, seed)


def _wide_cosine(dots):
    """A specular model as specular.py describes one, without a bound: ``(1 + R·V)/2``."""
    cosine = dots.n_l * dots.n_v()
    cosine *= 2.0
    cosine -= dots.l_v()
    cosine += 1.0
    cosine *= 0.5
    return cosine


WIDE = SpecularModel("WIDE", "Wide", "Specular ((1 + R·V)/2)^n, a wider lobe (a test's model)",
                     "spec = ((1 + R·V)/2)^n", _wide_cosine, frozenset({"n_v", "l_v"}))


def triangle_surface(normals, positions, material, materials, lighting, tolerance):
    """Separate triangles with their own corner normals, as a Surface (normals from the mesh)."""
    count = len(normals)
    corners = np.arange(3 * count).reshape(count, 3)
    mesh = mesh_of(positions.reshape(-1, 3), [tuple(c) for c in corners], face_material=material,
                                 corner_normals=normals.reshape(-1, 3))
    return Surface(mesh, materials, lighting, triangles=corners, triangle_face=np.arange(count),
                   fast_phong_tolerance=tolerance)


def test_a_specular_model_without_a_bound_has_its_materials_shaded_by_exact_phong(monkeypatch):
    # Before the registry carried bounds, taylor_error.py switched on PHONG and BLINN: a new
    # model silently got PHONG's bound (about 3x too small for this one) or none.
    wide = register_specular_model(monkeypatch, WIDE)
    gen = np.random.default_rng(12)
    normals, positions, _, _, lighting = random_scene(gen, 240, 0.6)
    materials = Materials.from_list([
        Material(ks=0.8, shininess=20.0, specular_model="PHONG"),
        Material(ks=0.8, shininess=20.0, specular_model="WIDE"),
        Material(ks=0.0, specular_model="WIDE"),  # no specular term: its model does not matter
    ])
    material = np.arange(240) % 3
    assert materials.specular_model.tolist() == [0, wide, wide]
    surface = triangle_surface(normals, positions, material, materials, lighting, FAST_PHONG_TOLERANCE)
    shader = MODELS["FAST_PHONG"].shader(surface)
    np.testing.assert_array_equal(shader.exact[material == 1], True)
    assert not shader.exact[material != 1].all(), "the other triangles keep their own bound"
    tri = np.repeat(np.arange(240), 12)
    bary = gen.dirichlet((1.0, 1.0, 1.0), len(tri))
    fast, phong = shader(tri, bary), MODELS["PHONG"].shader(surface)(tri, bary)
    mine = material[tri] == 1
    np.testing.assert_array_equal(fast[mine], phong[mine])
    assert np.abs(fast - phong).max() <= FAST_PHONG_TOLERANCE + 1e-6


def test_fine_triangles_under_a_distant_light_pass_the_default_tolerance():
    # The bench's kind of mesh: normals 1° apart, triangles 1 % of the light's distance.
    gen = np.random.default_rng(11)
    count = 2000
    normals = cone(unit(gen.normal(size=(count, 3))), math.radians(1.0), 3, gen)
    positions = gen.normal(size=(count, 1, 3)) + 0.01 * gen.normal(size=(count, 3, 3))
    lighting = Lighting(
        lights=(Light("POINT", position=(4.0, 3.0, 5.0)),), viewer=Viewer(position=(0.0, -8.0, 2.0))
    )
    materials = Materials.from_list([Material(shininess=32.0)])
    bound = bounds_of(normals, positions, np.zeros(count, np.int64), materials, lighting)
    assert np.mean(bound > 1 / 255) < 0.05, f"{np.mean(bound > 1 / 255):.1%} would fall back"


def test_an_unlit_triangle_has_no_error_bound_from_its_light():
    # Facing away from the only light (by more than any spread): both models give ambient.
    normals = np.repeat(np.array([[[0.0, 0.2, -1.0]]]), 3, axis=1)
    normals = unit(normals + np.array([[[0.3, 0, 0], [-0.3, 0, 0], [0, 0.3, 0]]]))
    positions = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    lighting = Lighting(lights=(Light("POINT", position=(0.3, 0.3, 3.0)),), viewer=Viewer(position=(0, 0, 5.0)))
    bound = bounds_of(normals, positions, np.zeros(1, np.int64), Materials.from_list([Material()]), lighting)
    assert bound[0] == 0.0
