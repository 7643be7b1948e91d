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

from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials
from addon.shading.taylor import FastPhong
from addon.shading.taylor_error import TAYLOR_REMAINDER, fast_phong_error_bounds, normal_spread
from addon.shading.vectors import normalize
from test_taylor import cone, unit


def barycentric_samples(per_triangle: int, gen) -> np.ndarray:
    """The corners, edge midpoints, centroid and random points: (k, 3) weights."""
    fixed = np.array(
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5], [1 / 3, 1 / 3, 1 / 3]]
    )
    random = gen.dirichlet((1.0, 1.0, 1.0), per_triangle)
    edges = gen.uniform(size=(per_triangle // 4, 1)) * np.array([[1.0, -1.0, 0.0]]) + [[0.0, 1.0, 0.0]]
    return np.concatenate([fixed, random, edges])


def random_scene(gen, count: int, spread: float):
    """Triangles with corner normals within ``spread`` radians, lights of every kind close to
    them and far, a perspective or orthographic camera, materials of both specular models."""
    axes = unit(gen.normal(size=(count, 3)))
    normals = cone(axes, spread, 3, gen)
    size = gen.choice([0.01, 0.1, 0.5], count)[:, None, None]
    positions = gen.normal(size=(count, 1, 3)) + size * gen.normal(size=(count, 3, 3))
    lights = []
    for kind in gen.choice(["SUN", "POINT", "SPOT"], gen.integers(1, 4)):
        color = tuple(gen.uniform(0.2, 2.0, 3))
        axis = tuple(unit(gen.normal(size=3)))
        position = tuple(gen.normal(size=3) * gen.choice([1.5, 4.0, 20.0]))
        frame = None
        if kind == "SPOT":  # pointed at the triangles, so the cone's edge crosses some
            axis = tuple(unit(np.asarray(position)))
            if gen.uniform() < 0.5:  # a non-uniformly scaled spot: a stretched cone
                z = np.asarray(axis)
                x = unit(np.cross(z, [0.3, 0.5, 0.8]))
                rotation = np.stack([x, np.cross(z, x), z], axis=1)
                frame = tuple(map(tuple, np.linalg.inv(rotation @ np.diag(gen.uniform(0.4, 2.5, 3)))))
        lights.append(Light(kind, color=color, position=position, axis=axis, spot_frame=frame,
                            spot_size=gen.uniform(0.3, 2.5), spot_blend=gen.choice([0.0, 0.2, 1.0])))
    if gen.uniform() < 0.5:
        viewer = Viewer(direction=tuple(unit(gen.normal(size=3))))
    else:
        viewer = Viewer(position=tuple(gen.normal(size=3) * gen.choice([2.0, 6.0, 30.0])))
    materials = Materials.from_list([
        Material(ka=gen.uniform(0, 0.3), kd=gen.uniform(0.2, 1.0), ks=gen.uniform(0.0, 1.0),
                 shininess=float(gen.choice([1.0, 5.0, 32.0, 200.0])),
                 diffuse_color=tuple(gen.uniform(0, 1, 3)), specular_color=tuple(gen.uniform(0, 1, 3)),
                 specular_model=str(gen.choice(["PHONG", "BLINN"])))
        for _ in range(3)
    ])
    attenuation = tuple(gen.choice([(1.0, 0.0, 0.0), (1.0, 0.3, 0.05), (0.2, 0.0, 0.5)]))
    lighting = Lighting(lights=tuple(lights), ambient=(0.3, 0.3, 0.3), attenuation=attenuation, viewer=viewer)
    material = gen.integers(0, 3, count)
    return normals, positions, material, materials, lighting


def true_errors(normals, positions, material, materials, lighting, bary):
    """(T,) the largest |fast Phong − Phong| over each triangle's samples and channels."""
    count = len(normals)
    fast = FastPhong(normals, positions.mean(1), material, materials, lighting)
    tri = np.repeat(np.arange(count), len(bary))
    weights = np.tile(bary, (count, 1))
    got = fast(tri, weights).astype(np.float64)
    points = np.einsum("sk,skc->sc", weights, positions[tri])
    n = normalize(np.einsum("sk,skc->sc", weights, normals[tri]))
    exact = illuminate(SurfaceSamples(points, n), materials.at(material[tri]), lighting).astype(np.float64)
    return np.abs(got - exact).max(axis=1).reshape(count, len(bary)).max(axis=1), np.abs(exact).max()


def bounds_of(normals, positions, material, materials, lighting):
    return fast_phong_error_bounds(
        tuple(normals[:, k].T for k in range(3)), tuple(positions[:, k].T for k in range(3)),
        material, materials, lighting,
    )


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
    # Normals 2w' apart on a great circle: w = max|Dₖ|/min|N| is known in closed form.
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
