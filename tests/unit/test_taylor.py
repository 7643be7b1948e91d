"""Fast Phong (Bishop & Weimer 1986) against exact values (spec, "Fast Phong, written out").

The coefficients against the spec's formulas and against finite differences of the exact
``L·N/|N|``; shading against exact Phong (normals interpolated and renormalised, then
illuminate()) where the method is exact — equal vertex normals, the centroid — and, where
it is not, the size of its error as a function of how far a triangle's normals spread.
"""

import math
from typing import NamedTuple

import numpy as np
import pytest

from addon.shading import taylor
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
from addon.shading.taylor import FastPhong, evaluate
from addon.shading.vectors import normalize
from geometry import cone, shade_fast_phong, taylor_coefficients, unit

rng = np.random.default_rng(1986)

SUN = Light("SUN", axis=tuple(normalize(np.array([0.3, -0.4, 0.8]))))
ORTHO = Viewer(direction=tuple(normalize(np.array([-0.2, -0.5, 0.85]))))
LAMBERT = Material(ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1, 1, 1))


def random_triangles(count, spread, gen=rng):
    """Vertex normals within ``spread`` of each other around random axes; random positions."""
    normals = cone(unit(gen.normal(size=(count, 3))), spread, 3, gen)
    positions = gen.normal(size=(count, 1, 3)) + 0.3 * gen.normal(size=(count, 3, 3))
    return normals, positions


def exact_phong(normals, positions, material, tri, bary, lighting):
    """PHONG: position and normal interpolated barycentrically, the normal renormalised."""
    points = np.einsum("sk,skc->sc", bary, positions[tri])
    n = normalize(np.einsum("sk,skc->sc", bary, normals[tri]))
    return lit(points, n, material[tri], lighting)


class Setup(NamedTuple):
    """A lighting and the material table the triangles' rows refer to."""

    lighting: Lighting
    materials: Materials


def setup(*lights, materials=(Material(),), viewer=ORTHO, **kw):
    return Setup(Lighting(lights=tuple(lights), viewer=viewer, **kw), Materials.from_list(list(materials)))


def lit(points, normals, rows, s: Setup):
    """illuminate() at the given points and normals, with rows of the setup's table."""
    return illuminate(SurfaceSamples(points, normals), s.materials.at(rows), s.lighting)


def fast_phong(normals, centroids, material, tri, bary, s: Setup):
    """shade_fast_phong() with the setup's table and lighting."""
    return shade_fast_phong(normals, centroids, material, s.materials, tri, bary, s.lighting)


def spec_literal(A, B, C, L):
    """The spec's formulas, transcribed as written."""
    a, b, c = A @ L, B @ L, C @ L
    d, e, f = (A * A).sum(1), (A * B).sum(1), (A * C).sum(1)
    g, h, i = (B * B).sum(1), (B * C).sum(1), (C * C).sum(1)
    r = np.sqrt(i)
    return np.array(
        [
            c / r,
            (b * i - c * h) / (i * r),
            (a * i - c * f) / (i * r),
            (3 * c * h**2 - c * g * i - 2 * b * h * i) / (2 * i**2 * r),
            (3 * c * f * h - c * e * i - b * f * i - a * h * i) / (i**2 * r),
            (3 * c * f**2 - c * d * i - 2 * a * f * i) / (2 * i**2 * r),
        ]
    )


def exact_function(A, B, C, L, x, y):
    n = A * x + B * y + C
    return (n @ L) / np.linalg.norm(n, axis=1)


# --- the coefficients --------------------------------------------------------------------


def test_coefficients_are_the_spec_formulas():
    A, B, C = rng.normal(size=(3, 500, 3)) * [[[0.3]], [[0.3]], [[1.0]]]
    L = unit(rng.normal(size=3))
    np.testing.assert_allclose(taylor_coefficients(A, B, C, L), spec_literal(A, B, C, L), rtol=1e-12, atol=1e-12)


def test_value_at_the_expansion_point_is_exact():
    A, B, C = rng.normal(size=(3, 500, 3))
    L = unit(rng.normal(size=(500, 3)))  # one light direction per triangle
    coefficients = taylor_coefficients(A, B, C, L)
    exact = np.einsum("tc,tc->t", C, L) / np.linalg.norm(C, axis=1)
    np.testing.assert_allclose(coefficients[0], exact, rtol=0, atol=1e-12)
    np.testing.assert_allclose(evaluate(coefficients, np.zeros(500), np.zeros(500)), exact, rtol=0, atol=1e-12)


def test_derivatives_match_finite_differences_of_the_exact_function():
    # Fields from unit vertex normals up to 60° apart, as a triangle's would be.
    normals = cone(unit(rng.normal(size=(300, 3))), math.radians(60), 3, rng)
    A, B, C = normals[:, 1] - normals[:, 0], normals[:, 2] - normals[:, 0], normals.mean(1)
    L = unit(rng.normal(size=3))
    t0, t1, t2, t3, t4, t5 = taylor_coefficients(A, B, C, L)
    h = 1e-4

    def F(x, y):
        return exact_function(A, B, C, L, np.reshape(x, (-1, 1)), np.reshape(y, (-1, 1)))

    # ∂F/∂x = T2, ∂F/∂y = T1; ∂²F/∂x² = 2·T5, ∂²F/∂x∂y = T4, ∂²F/∂y² = 2·T3 (central differences).
    np.testing.assert_allclose((F(h, 0) - F(-h, 0)) / (2 * h), t2, atol=1e-7)
    np.testing.assert_allclose((F(0, h) - F(0, -h)) / (2 * h), t1, atol=1e-7)
    np.testing.assert_allclose((F(h, 0) - 2 * F(0, 0) + F(-h, 0)) / h**2, 2 * t5, atol=1e-5)
    np.testing.assert_allclose((F(0, h) - 2 * F(0, 0) + F(0, -h)) / h**2, 2 * t3, atol=1e-5)
    np.testing.assert_allclose((F(h, h) - F(h, -h) - F(-h, h) + F(-h, -h)) / (4 * h * h), t4, atol=1e-5)
    # And the polynomial is F to third order: halving the step divides the error by ~8.
    x, y = rng.uniform(-1, 1, (2, 300))
    coefficients = np.array([t0, t1, t2, t3, t4, t5])
    errors = [np.abs(evaluate(coefficients, s * x, s * y) - F(s * x, s * y)) for s in (0.02, 0.01)]
    assert np.median(errors[0] / errors[1]) == pytest.approx(8.0, rel=0.1)


def test_coefficients_do_not_depend_on_the_scale_of_the_normals():
    A, B, C = rng.normal(size=(3, 50, 3)) * [[[0.3]], [[0.3]], [[1.0]]]
    L = unit(rng.normal(size=3))
    np.testing.assert_allclose(
        taylor_coefficients(7 * A, 7 * B, 7 * C, L), taylor_coefficients(A, B, C, L), rtol=1e-12, atol=1e-14
    )
    for scale in (1e-200, 1e200):  # |C|² would underflow, overflow
        scaled = taylor_coefficients(scale * A, scale * B, scale * C, L)
        np.testing.assert_allclose(scaled, taylor_coefficients(A, B, C, L), rtol=1e-12, atol=1e-14)


def test_a_zero_normal_at_the_expansion_point_gives_zero_coefficients_not_nan():
    s = math.sqrt(3) / 2
    cancelling = np.array([[1.0, 0, 0], [-0.5, s, 0], [-0.5, -s, 0]])  # C = 0 up to rounding
    zero = np.zeros((3, 3))
    fine = np.array([[0, 0, 1.0], [0, 0.1, 1], [0.1, 0, 1]])
    normals = np.stack([cancelling, zero, fine])
    A, B, C = normals[:, 1] - normals[:, 0], normals[:, 2] - normals[:, 0], normals.mean(1)
    with np.errstate(all="raise"):
        coefficients = taylor_coefficients(A, B, C, SUN.axis)
    assert np.all(coefficients[:, :2] == 0.0)
    assert np.all(np.isfinite(coefficients)) and coefficients[0, 2] > 0

    # Shading: those triangles get ambient light only, like a zero normal in illuminate().
    material = Material(ka=0.25, diffuse_color=(1.0, 0.5, 0.25))
    bary = rng.dirichlet([1, 1, 1], 30)
    with np.errstate(all="raise"):
        colors = fast_phong(
            normals,
            np.zeros((3, 3)),
            np.zeros(3, int),
            np.repeat([0, 1, 2], 10),
            bary,
            setup(SUN, Light("POINT", position=(0, 0, 0)), materials=[material], viewer=Viewer(position=(0, 0, 0))),
        )
    np.testing.assert_allclose(colors[:20], np.tile([0.25, 0.125, 0.0625], (20, 1)), rtol=1e-6)
    assert np.all(np.isfinite(colors))


# --- shading where the method is exact -----------------------------------------------------


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_equal_vertex_normals_give_exact_phong_and_gouraud(model):
    count, per = 200, 20
    normal = unit(rng.normal(size=(count, 3)))
    normals = np.repeat(normal[:, None], 3, axis=1)
    positions = rng.normal(size=(count, 3, 3))
    tri = np.repeat(np.arange(count), per)
    bary = rng.dirichlet([1, 1, 1], len(tri))
    material = np.zeros(count, int)
    lighting = setup(SUN, materials=[Material(specular_model=model, shininess=20)])
    fast = fast_phong(normals, positions.mean(1), material, tri, bary, lighting)
    np.testing.assert_allclose(fast, exact_phong(normals, positions, material, tri, bary, lighting), atol=1e-6)
    # GOURAUD: lit at the vertices, colours interpolated.
    corners = lit(positions.reshape(-1, 3), normals.reshape(-1, 3), np.zeros(3 * count, int), lighting)
    gouraud = np.einsum("sk,skc->sc", bary, corners.reshape(count, 3, 3)[tri])
    np.testing.assert_allclose(fast, gouraud, atol=1e-6)
    assert fast.dtype == np.float32 and fast.shape == (len(tri), 3)


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_at_the_centroid_fast_phong_is_exact_under_several_lights(model):
    # L, V, f_att and S are held at the centroid, and the polynomials are exact there.
    # Its own generator: drawn from the module's, the triangles depended on which tests ran
    # before (run alone, a centroid came near enough to the point light for f_att ≥ 0.9,
    # which the check of "all below 0.9" refused; the median says what it meant).
    gen = np.random.default_rng(2024)
    count = 300
    normals, positions = random_triangles(count, math.radians(40), gen)
    centroids = positions.mean(1)
    lights = (
        SUN,
        Light("POINT", color=(1.0, 0.8, 0.6), position=(2.0, 1.0, 3.0)),
        Light("SPOT", color=(0.5, 0.5, 1.0), position=(0.0, 0.0, 4.0), axis=(0, 0, 1), spot_size=1.5, spot_blend=0.4),
    )
    materials = [
        Material(specular_model=model),
        Material(ka=0.1, kd=0.6, ks=0.9, shininess=7, diffuse_color=(1, 0.2, 0.1), specular_model=model),
    ]
    lighting = setup(
        *lights, materials=materials, viewer=Viewer(position=(1.0, -5.0, 2.0)), attenuation=(0.5, 0.3, 0.1)
    )
    material = gen.integers(0, 2, count)
    fast = fast_phong(normals, centroids, material, np.arange(count), np.full((count, 3), 1 / 3), lighting)
    exact = lit(centroids, normalize(normals.mean(1)), material, lighting)
    np.testing.assert_allclose(fast, exact, atol=1e-6)
    # The point and spot lights really do attenuate here, and the spot's cone and blend both show.
    distance = np.linalg.norm(centroids - lights[1].position, axis=1)
    attenuated = attenuation(distance, (0.5, 0.3, 0.1))
    assert np.all(attenuated <= 1.0) and np.median(attenuated) < 0.5, np.median(attenuated)
    cone_factor = spot_factor(normalize(lights[2].position - centroids), lights[2])
    assert np.any(cone_factor == 0) and np.any((cone_factor > 0) & (cone_factor < 1))


def test_a_sun_is_not_attenuated():
    normals, positions = random_triangles(50, math.radians(20))
    bary = rng.dirichlet([1, 1, 1], 500)
    tri = rng.integers(0, 50, 500)
    args = normals, positions.mean(1), np.zeros(50, int), tri, bary
    plain = fast_phong(*args, setup(SUN))
    np.testing.assert_array_equal(fast_phong(*args, setup(SUN, attenuation=(4.0, 1.0, 1.0))), plain)
    point = Light("POINT", position=(0.0, 0.0, 20.0))
    weak = fast_phong(*args, setup(point, attenuation=(4.0, 1.0, 1.0)))
    strong = fast_phong(*args, setup(point))
    lit = strong.sum(1) > 0.2 * 3 * 0.8 + 1e-3  # more than the ambient term
    assert np.all(weak[lit] < strong[lit])


# --- the approximation error -------------------------------------------------------------

SPREAD_SEED = 17


def test_error_against_exact_phong_grows_with_the_normals_spread():
    """Sun and orthographic viewer: L, V are constant, the only approximation is Taylor's.

    Spread: a triangle's three vertex normals lie in a cone of that apex angle around a
    random axis (so any two are at most that far apart). Errors over lit samples
    (exact N̂·L > 0): the diffuse factor alone (Lambert material), and the full colour of
    the default material (ka 0.2, kd 0.8, ks 0.5, n 32), PHONG and BLINN.
    """
    gen = np.random.default_rng(SPREAD_SEED)  # its own stream: the table does not depend on which tests ran before
    count, per = 4000, 64
    tri = np.repeat(np.arange(count), per)
    bary = gen.dirichlet([1, 1, 1], len(tri))
    material = np.zeros(count, int)
    rows = []
    for degrees in (5, 10, 17, 20, 35):
        normals, positions = random_triangles(count, math.radians(degrees), gen)
        args = normals, positions.mean(1), material, tri, bary

        def errors(lighting, normals=normals, positions=positions, args=args):
            exact = exact_phong(normals, positions, material, tri, bary, lighting)
            return np.abs(fast_phong(*args, lighting) - exact).max(1), exact

        diffuse, exact_diffuse = errors(setup(SUN, materials=[LAMBERT]))
        lit = exact_diffuse[:, 0] > 0.0
        phong, _ = errors(setup(SUN))
        blinn, _ = errors(setup(SUN, materials=[Material(specular_model="BLINN")]))
        # Bishop & Weimer's original choice, the expansion about vertex 0 (x = b1, y = b2),
        # for the spec's "3 to 5 times" comparison.
        n0, n1, n2 = normals[:, 0], normals[:, 1], normals[:, 2]
        about_vertex = evaluate(taylor_coefficients(n1 - n0, n2 - n0, n0, SUN.axis)[:, tri], bary[:, 1], bary[:, 2])
        vertex = np.abs(np.clip(about_vertex, 0, 1) - exact_diffuse[:, 0])
        row = [degrees]
        for e in (diffuse, vertex, phong, blinn):
            row += [e[lit].max(), np.percentile(e[lit], 99)]
        rows.append(row)
    # Shown with pytest -s (or on failure).
    print("\n|fast Phong - exact Phong| over lit samples: max, 99th percentile")
    print("spread  diffuse (centroid)   diffuse (vertex 0)   colour PHONG n=32    colour BLINN n=32")
    for r in rows:
        print(f"{r[0]:4d}°  " + "  ".join(f"{r[k]:.5f} {r[k + 1]:.5f}" for k in range(1, 9, 2)))
    table = np.array(rows)
    # Every 99th percentile and the worst diffuse errors grow with the spread. (The worst
    # colour error is one sample in a highlight, where n = 32 multiplies the cosine's
    # error by up to 16: between 17° and 20° it goes either way, depending on the seed.)
    for column in (1, 2, 3, 4, 6, 8):
        assert np.all(np.diff(table[:, column]) > 0), f"error does not grow with the spread (column {column})"
    small = table[:, 0] < 20
    assert np.all(table[small, 6] < 1 / 255) and np.all(table[small, 8] < 1 / 255)
    # The spec's measurements of the centroid expansion: worst diffuse error 0.0027 at 17°, 0.023 at 35°.
    assert table[2, 1] < 0.004 and table[4, 1] < 0.03
    # ... and 3 to 5 times more accurate than the expansion about a vertex.
    assert np.all(table[:, 3] > 2.5 * table[:, 1])


# --- materials, viewer, plumbing ---------------------------------------------------------


@pytest.mark.parametrize("models", [("PHONG", "PHONG"), ("BLINN", "BLINN"), ("PHONG", "BLINN")])
def test_per_triangle_materials_pick_their_rows(models):
    count = 100
    normals, positions = random_triangles(count, math.radians(25))
    materials = [
        Material(ka=0.3, kd=0.7, ks=0.4, shininess=12, diffuse_color=(0.9, 0.3, 0.1), specular_model=models[0]),
        Material(
            ka=0.1,
            kd=0.5,
            ks=0.9,
            shininess=60,
            diffuse_color=(0.1, 0.4, 0.9),
            specular_color=(1, 1, 0.5),
            specular_model=models[1],
        ),
    ]
    lights = (SUN, Light("POINT", position=(3.0, 0.0, 3.0)))
    viewer = Viewer(position=(0.0, -4.0, 1.0))
    tri = np.repeat(np.arange(count), 30)
    bary = rng.dirichlet([1, 1, 1], len(tri))
    material = rng.integers(0, 2, count)
    both = fast_phong(
        normals, positions.mean(1), material, tri, bary, setup(*lights, materials=materials, viewer=viewer)
    )
    for row in (0, 1):
        alone = fast_phong(
            normals,
            positions.mean(1),
            np.zeros(count, int),
            tri,
            bary,
            setup(*lights, materials=[materials[row]], viewer=viewer),
        )
        mine = material[tri] == row
        np.testing.assert_allclose(both[mine], alone[mine], atol=1e-6)
    # The two materials do give different colours, so a wrong row would show.
    other = fast_phong(
        normals, positions.mean(1), 1 - material, tri, bary, setup(*lights, materials=materials, viewer=viewer)
    )
    assert np.abs(other - both).max() > 0.1


def test_sample_order_and_chunks_do_not_change_the_result(monkeypatch):
    count = 300
    normals, positions = random_triangles(count, math.radians(30))
    tri = np.repeat(np.arange(count), 25)  # runs: gathered by np.repeat
    bary = rng.dirichlet([1, 1, 1], len(tri))
    lighting = setup(SUN, Light("POINT", position=(1.0, 2.0, 3.0)), viewer=Viewer(position=(0.0, 0.0, 5.0)))
    args = normals, positions.mean(1), np.zeros(count, int)
    reference = fast_phong(*args, tri, bary, lighting)
    order = rng.permutation(len(tri))  # scattered: gathered by np.take
    shuffled = fast_phong(*args, tri[order], bary[order], lighting)
    np.testing.assert_allclose(shuffled, reference[order], atol=1e-7)
    monkeypatch.setattr(taylor, "CHUNK", 1000)
    np.testing.assert_allclose(fast_phong(*args, tri, bary, lighting), reference, atol=1e-7)


def test_built_once_it_shades_chunk_after_chunk():
    count = 200
    normals, positions = random_triangles(count, math.radians(30))
    tri = rng.integers(0, count, 3000)
    bary = rng.dirichlet([1, 1, 1], len(tri))
    material = rng.integers(0, 2, count)
    lighting, table = setup(
        SUN,
        Light("POINT", position=(1.0, 2.0, 3.0)),
        materials=[Material(), Material(specular_model="BLINN", diffuse_color=(0.2, 0.9, 0.3))],
        viewer=Viewer(position=(0.0, 0.0, 5.0)),
    )
    shader = FastPhong(normals, positions.mean(1), material, table, lighting)
    chunks = np.concatenate([shader(tri[:1000], bary[:1000]), shader(tri[1000:], bary[1000:])])
    whole = shade_fast_phong(normals, positions.mean(1), material, table, tri, bary, lighting)
    np.testing.assert_array_equal(chunks, whole)


def test_a_viewer_is_needed_only_with_a_specular_term():
    normals, positions = random_triangles(10, math.radians(10))
    tri, bary = np.arange(10), np.full((10, 3), 1 / 3)
    args = normals, positions.mean(1), np.zeros(10, int), tri, bary
    with pytest.raises(ValueError, match="viewer"):
        fast_phong(*args, setup(SUN, viewer=None))
    matte = fast_phong(*args, setup(SUN, materials=[LAMBERT], viewer=None))
    exact = lit(positions.mean(1), normalize(normals.mean(1)), np.zeros(10, int), setup(SUN, materials=[LAMBERT]))
    np.testing.assert_allclose(matte, exact, atol=1e-6)
    # A shiny material on triangles without samples does not count.
    blind, shiny_unused = setup(SUN, materials=[LAMBERT, Material()], viewer=None)
    material = np.r_[np.zeros(10, int), 1]
    shader = FastPhong(
        np.r_[normals, normals[:1]], np.r_[positions.mean(1), [[0, 0, 0]]], material, shiny_unused, blind
    )
    np.testing.assert_allclose(shader(tri, bary), matte, atol=1e-7)
    with pytest.raises(ValueError, match="viewer"):  # ... until a sample lands on it
        shader(np.array([10]), np.full((1, 3), 1 / 3))


def test_no_lights_is_ambient_and_no_samples_is_empty():
    normals, positions = random_triangles(5, math.radians(10))
    material = Material(ka=0.5, diffuse_color=(0.2, 0.4, 0.6))
    args = normals, positions.mean(1), np.zeros(5, int)
    colors = fast_phong(*args, np.arange(5), np.full((5, 3), 1 / 3), setup(materials=[material], ambient=(1, 1, 0.5)))
    np.testing.assert_allclose(colors, np.tile([0.1, 0.2, 0.15], (5, 1)), rtol=1e-6)
    empty = fast_phong(*args, np.zeros(0, int), np.zeros((0, 3)), setup(SUN))
    assert empty.shape == (0, 3) and empty.dtype == np.float32
    with pytest.raises(ValueError, match="triangle"):
        fast_phong(*args, np.array([5]), np.full((1, 3), 1 / 3), setup(SUN))
