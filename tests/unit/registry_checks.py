"""Checks that every entry of the core's registries must pass, as functions (a helper module):
the tests loop over the registries with them, and an entry added by a test (or by
docs/architecture.md's walkthrough) is checked by the same code.
"""

from __future__ import annotations

import numpy as np

from addon.shading import specular
from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials
from addon.shading.taylor import FastPhong
from addon.shading.taylor_error import fast_phong_error_bounds
from addon.shading.vectors import normalize
from geometry import cone, unit


def barycentric_samples(per_triangle: int, gen) -> np.ndarray:
    """The corners, edge midpoints, centroid and random points: (k, 3) weights."""
    fixed = np.array(
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5], [1 / 3, 1 / 3, 1 / 3]]
    )
    random = gen.dirichlet((1.0, 1.0, 1.0), per_triangle)
    edges = gen.uniform(size=(per_triangle // 4, 1)) * np.array([[1.0, -1.0, 0.0]]) + [[0.0, 1.0, 0.0]]
    return np.concatenate([fixed, random, edges])


def random_scene(gen, count: int, spread: float, models=("PHONG", "BLINN")):
    """Triangles with corner normals within ``spread`` radians, lights of every kind close to
    them and far, a perspective or orthographic camera, materials of the specular ``models``."""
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
                 specular_model=str(gen.choice(list(models))))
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


def check_bound_holds(model_id: str, seed: int) -> None:
    """A specular model's own bound (specular.py) is never below the true error, on materials
    of it alone; a model without one gets an infinite bound on its shiny materials' triangles
    (exact Phong shades them)."""
    gen = np.random.default_rng(70 + seed)
    scene = random_scene(gen, 200, (0.1, 0.5, 1.5)[seed % 3], models=(model_id,))
    normals, positions, material, materials, lighting = scene
    bound = bounds_of(*scene)
    if specular.SPECULAR_MODELS[specular.specular_index(model_id)].bound is None:
        shiny = materials.ks[material] > 0.0
        assert np.all(np.isinf(bound[shiny]))
        return
    error, largest = true_errors(*scene, barycentric_samples(30, gen))
    assert np.all(error <= bound + 4e-7 * max(largest, 1.0)), f"{model_id}: worst {(error - bound).max():.3g}"


def check_lobe(model: specular.SpecularModel) -> None:
    """A specular model's lobe is the spec's clamped power, 0 where the light is behind; and
    its bound holds: for cosines x, y ≤ top with |x − y| ≤ error, |spec(x) − spec(y)| ≤ the
    bound's error and spec ≤ its top (fast Phong's bound trusts it). A lobe of another shape
    (a normalised one) overrides ``LOBE_FORMULAS``."""
    lobe = model.lobe
    formula = LOBE_FORMULAS[lobe.id]
    cosine = np.concatenate([np.linspace(-1.5, 1.5, 301), [0.0, 1.0, -0.0]])
    n_dot_l = np.tile([0.7, 0.0, -0.2, 1.0], len(cosine) // 4 + 1)[: len(cosine)]
    for shininess in (1.0, 3.5, 64.0, np.full(len(cosine), 12.0)):
        got = lobe.evaluate(cosine.copy(), shininess, n_dot_l, np.empty_like(cosine))
        expected = np.where(n_dot_l > 0.0, formula(np.clip(cosine, 0.0, 1.0), shininess), 0.0)
        # An integer n is raised by repeated squaring, which rounds once a product: within
        # 2^k·2^-53 after k squarings (n = 64: 7e-15), where pow() is within an ulp or two.
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=0.0, err_msg=model.id)
    gen = np.random.default_rng(3)
    count = 20000
    top = gen.uniform(-0.2, 1.3, count)
    error = np.exp(gen.uniform(np.log(1e-6), np.log(0.5), count))
    x = top - gen.uniform(0.0, 1.0, count) * error * 3
    y = np.clip(x + gen.uniform(-1.0, 1.0, count) * error, None, top)
    shininess = gen.choice([1.0, 4.0, 32.0, 500.0], count)
    lit = np.ones(count)
    spec_x = lobe.evaluate(x.copy(), shininess, lit, np.empty(count))
    spec_y = lobe.evaluate(y.copy(), shininess, lit, np.empty(count))
    highest, bound = lobe.bound(top, error, shininess)
    assert np.all(spec_x <= highest * (1 + 1e-15) + 1e-300) and np.all(spec_y <= highest * (1 + 1e-15) + 1e-300)
    assert np.all(np.abs(spec_x - spec_y) <= bound * (1 + 1e-12) + 1e-300), model.id


# Each lobe's formula, written out (a new lobe adds its own here, from its definition).
LOBE_FORMULAS = {"CLAMPED_POWER": lambda c, n: c**n}
