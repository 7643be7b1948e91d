"""How far FAST_PHONG can be from PHONG on a triangle: one bound per triangle.

The spec ("Fast Phong is error-bounded") asks that a triangle whose Taylor error could
exceed the tolerance be shaded by exact Phong. :func:`fast_phong_error_bounds` gives, per
triangle, a number never below ``max |FAST_PHONG − PHONG|`` over the triangle's samples
and the three channels (docs/theory.md, "Fast Phong's error bound", derives each step):

1. **The polynomials.** With ``N = C + D`` on the triangle (``C`` at the centroid, ``D`` a
   convex combination of the corners' ``Dₖ = Nₖ − C``), ``w = max|Dₖ| / min|N|``. Along a
   ray from the centroid, ``W·N̂`` (``|W| = 1``) is ``K·cos θ(t)``, whose third derivative is
   at most ``√18·w³``; the second-order Taylor remainder is then at most ``w³/√2``
   (``e_T``) for every polynomial fast Phong evaluates (``N̂·L``, ``N̂·V``, ``N̂·H``).
2. **What fast Phong holds at the centroid.** ``L``, ``V``, ``f_att`` and ``S`` are the
   centroid's. A unit vector toward a point at distance ``d`` moves, for a sample at
   ``c + r``, by ``J·r + ρ`` with ``J = −(I − u·uᵀ)/d`` and ``|ρ| ≤ (R/(d − R))²/√2``
   (``R``: the largest corner distance from the centroid). The first-order part of each
   error is linear in ``r``, so its largest value on the triangle is at a corner and is
   computed exactly; the rest is bounded. ``f_att`` is monotone in the distance, which
   lies in ``d − u·r + [0, R²/(2(d − R))]``; ``S`` in the cosine to the spot axis.
3. **The terms.** Diffuse: ``e_T`` plus how far ``N̂·L`` moves with ``L``. The specular
   cosine: each specular model's own bound (``specular.py``: ``2e_T(2 + e_T)`` for PHONG's
   ``R·V = 2(N̂·L)(N̂·V) − L·V``, ``e_T`` for BLINN's ``N̂·H``, plus how far it moves with
   ``L`` and ``V``), then its lobe's (``|xⁿ − yⁿ| ≤ n·mⁿ⁻¹·|x − y|`` with ``m`` an upper
   bound of both cosines on the triangle). A model without a bound makes the bound
   infinite on its materials' triangles, which exact Phong then shades. Where ``N̂·L`` may
   change sign on the triangle, the highlight may be cut at the terminator by one model and
   not the other: the bound is then the highlight's largest value ``mⁿ``. A light that
   cannot reach the triangle's front (``N̂·L ≤ 0`` everywhere, for both) adds nothing.
4. **The sum.** The equation's own sum (``equation.Accumulator``) of, per light and per
   term, the bound of ``|x_fast − x_exact|``: ``Δ(F)·x_max + F_max·e_x`` with ``F`` the held
   factors' product (``lighting.LIGHT_FACTORS``; factors given per sample multiply both
   models alike and add nothing), so per channel ``Σ Il·(Δ(F)·(kd·Od·d_max + ks·Os·mⁿ) +
   F_max·(kd·Od·e_d + ks·Os·e_s))``; the ambient term is the same in both models. With
   several groups of terms (split outputs) the bound is the largest group's.

Everything is per triangle (no per-sample work), and nearly all of it on one number per
triangle: each vector quantity enters only through its dot products with the corners'
offsets ``rₖ`` from the centroid (``Σ rₖ = 0``, so two of them are formed), the
centroid's normal and the held ``L`` and ``V``. Triangles are taken in chunks so that
the temporaries stay in cache.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import equation
from .equation import FULL, Accumulator, Coefficients, Outputs, TriangleLight, TriangleMaterials
from .held import Held, Triangles, along, dot, extent
from .lighting import Light, Lighting, factor_interval
from .materials import Materials, rows_in_use
from .mesh import FloatArray, IntArray

# The third derivative of K·cos θ(t) along a ray is at most √18·w³ (theory.md), so the
# second-order remainder is at most √18/6·w³ = w³/√2.
TAYLOR_REMAINDER = math.sqrt(18.0) / 6.0

# The spec's default: a step of an 8-bit channel.
FAST_PHONG_TOLERANCE = 1.0 / 255.0


# Triangles per chunk: the temporaries (a few dozen rows of this many numbers) stay in cache
# and are reused from the allocator's free lists instead of being faulted in afresh.
CHUNK = 1 << 13


def normal_spread(n0: FloatArray, n1: FloatArray, n2: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``w = max|Nₖ − C| / min|N|`` over each triangle, and the centroid's unit normal.

    ``n0, n1, n2``: (3, T) corner normals; ``C`` their mean. ``min|N|`` is bounded below two
    ways, and the larger is used: ``|C| − max|Dₖ|`` (triangle inequality) and
    ``√(|C|² + 2·min(0, minₖ C·Dₖ))`` (``|C + D|² ≥ |C|² + 2C·D``, linear in ``D``). Where
    neither is positive, ``w`` is infinite. With ``A = N₁ − N₀``, ``B = N₂ − N₀``:
    ``D₀ = −(A + B)/3``, ``D₁ = (2A − B)/3``, ``D₂ = (2B − A)/3``, so only the six dot
    products of ``A, B, C`` are formed.
    """
    a, b = n1 - n0, n2 - n0
    c = (n0 + n1 + n2) / 3.0
    aa, ab, bb, ac, bc, cc = (np.einsum("ij,ij->j", x, y) for x, y in ((a, a), (a, b), (b, b), (a, c), (b, c), (c, c)))
    spread2 = np.maximum(np.maximum(aa + 2.0 * ab + bb, 4.0 * aa - 4.0 * ab + bb), aa - 4.0 * ab + 4.0 * bb) / 9.0
    lowest = np.minimum(np.minimum(-(ac + bc), 2.0 * ac - bc), 2.0 * bc - ac) / 3.0  # minₖ C·Dₖ
    spread, c_len = np.sqrt(np.maximum(spread2, 0.0)), np.sqrt(cc)
    r_min = np.maximum(c_len - spread, np.sqrt(np.maximum(cc + 2.0 * np.minimum(lowest, 0.0), 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(r_min > 0.0, spread / np.where(r_min > 0.0, r_min, 1.0), np.inf)
    return w, c / np.where(c_len > 0.0, c_len, 1.0)


def fast_phong_error_bounds(
    corner_normals: tuple[FloatArray, FloatArray, FloatArray],
    corner_points: tuple[FloatArray, FloatArray, FloatArray],
    triangle_material: IntArray,
    materials: Materials,
    lighting: Lighting,
    diffuse_max: FloatArray | None = None,
    outputs: Outputs = FULL,
) -> FloatArray:
    """(T,) upper bounds of ``|FAST_PHONG − PHONG|`` on each triangle, over its samples,
    channels and groups of ``outputs`` (the module's docstring; docs/theory.md, "Fast
    Phong's error bound").

    ``corner_normals`` and ``corner_points``: per triangle corner, (3, T) unit normals and
    world positions. ``diffuse_max`` (M, 3): per material row, the largest ``Od`` a sample
    may have (a texture's largest value); the table's ``Od`` where not given.
    """
    material = np.asarray(triangle_material, np.int64).ravel()
    count = len(material)
    out = np.zeros(count)
    if not count or not lighting.lights:
        return out
    rows = rows_in_use(material, len(materials))
    od = materials.diffuse if diffuse_max is None else np.maximum(diffuse_max, materials.diffuse)
    # The terms whose fast value differs from the exact one: those summed over the lights (the
    # others are the same in both), a term that reads V only with a viewer and a weight in use.
    coefficients = Coefficients(materials.ka, materials.kd, materials.ks, od.T, materials.specular.T)
    lit = [t for t in equation.TERMS if t.id in outputs and t.per_light
           and (not t.needs_viewer or (lighting.viewer is not None and np.any(t.weight(coefficients)[:, rows])))]
    table = _Rows(coefficients, np.maximum(materials.shininess, 1.0), materials.specular_model,
                  tuple(np.unique(materials.specular_model[rows]).tolist()))
    normals = [np.asarray(n, np.float64) for n in corner_normals]
    points = [np.asarray(p, np.float64) for p in corner_points]
    # Infinite terms (normals that cancel, a light on the triangle) times zero ones give NaN:
    # the bound is then infinite, and the triangle is shaded by exact Phong.
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        for start in range(0, count, CHUNK):
            part = slice(start, start + CHUNK)
            out[part] = _bounds([n[:, part] for n in normals], [p[:, part] for p in points], material[part],
                                table, lit, lighting, outputs)
    return np.where(np.isnan(out), np.inf, out)


@dataclass(frozen=True, eq=False)
class _Rows:
    """The material table as the bound reads it, per row: the coefficients (``Od`` its largest),
    ``n``, the specular model; and the models of the rows in use."""

    coefficients: Coefficients
    shininess: FloatArray
    model: np.ndarray
    models: tuple[int, ...]

    def of(self, material: IntArray) -> tuple[Coefficients, TriangleMaterials]:
        c = self.coefficients
        picked = Coefficients(c.ka[material], c.kd[material], c.ks[material], c.od[:, material], c.os[:, material])
        return picked, TriangleMaterials(picked.ks, self.shininess[material], self.model[material], self.models)


def _held_light(light: Light, triangles: Triangles) -> Held:
    return triangles.held(direction=light.axis) if light.kind == "SUN" else triangles.held(point=light.position)


def _bounds(normals: list[FloatArray], points: list[FloatArray], material: IntArray, table: _Rows, lit: list,
            lighting: Lighting, outputs: Outputs) -> FloatArray:
    """The bounds of one chunk of triangles: per light and per term summed over the lights,
    ``Δ(F)·x_max + F_max·e_x`` into the equation's own sum."""
    w, unit_c = normal_spread(*normals)
    taylor = TAYLOR_REMAINDER * w**3
    triangles = Triangles.of(points)
    normal_along = along(unit_c, triangles.offsets)
    coefficients, mine = table.of(material)
    total = Accumulator(outputs, len(material), {t.id: t.weight(coefficients) for t in lit})
    view = n_v = None
    if any(t.needs_viewer for t in lit):
        viewer = lighting.viewer
        view = triangles.held(viewer.position, viewer.direction)
        n_v = dot(view.u, unit_c)
    for light in lighting.lights:
        held = _held_light(light, triangles)
        factor_change, factor_max = factor_interval(light, lighting, held, triangles)
        n_l = dot(held.u, unit_c)
        # How far N̂·L moves with L on the triangle: the linear part exactly, the rest bounded.
        light_shift = extent(held.linear(normal_along, n_l)) + w * held.moved + held.rho
        reach = n_l + w + np.maximum(light_shift, taylor)  # N̂·L can be no larger anywhere, for either model
        on_triangles = TriangleLight(held, view, normal_along, n_l, n_v, w, taylor, light_shift, reach)
        il = np.asarray(light.color, np.float64)[:, None]
        for t in lit:
            top, error = t.bound(on_triangles, mine)
            total.light(t.id, factor_change * top + factor_max * error, il)
    return np.max(total.result(), axis=0)
