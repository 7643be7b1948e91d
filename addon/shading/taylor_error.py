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
   cosine: ``2e_T(2 + e_T)`` (PHONG's ``R·V = 2(N̂·L)(N̂·V) − L·V``) or ``e_T`` (BLINN's
   ``N̂·H``) plus how far it moves with ``L`` and ``V``; after the power,
   ``|xⁿ − yⁿ| ≤ n·mⁿ⁻¹·|x − y|`` with ``m`` an upper bound of both cosines on the
   triangle. Where ``N̂·L`` may change sign on the triangle, the highlight may be cut at the
   terminator by one model and not the other: the bound is then the highlight's largest
   value ``mⁿ``. A light that cannot reach the triangle's front (``N̂·L ≤ 0`` everywhere,
   for both) adds nothing.
4. **The sum.** Per channel, ``Σ Il·(Δ(f·S)·(kd·Od·d_max + ks·Os·mⁿ) + (f·S)_max·(kd·Od·e_d
   + ks·Os·e_s))``: the ambient term is the same in both models.

Everything is per triangle (no per-sample work): a few dozen array passes over the
triangles for each light.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .illumination import Lighting, attenuation, cone_of_cosine
from .materials import Materials
from .mesh import FloatArray, IntArray
from .specular import specular_index
from .vectors import cm_dot, cm_unit

# The third derivative of K·cos θ(t) along a ray is at most √18·w³ (theory.md), so the
# second-order remainder is at most √18/6·w³ = w³/√2.
TAYLOR_REMAINDER = math.sqrt(18.0) / 6.0

_BLINN = specular_index("BLINN")

# The spec's default: a step of an 8-bit channel.
FAST_PHONG_TOLERANCE = 1.0 / 255.0


def normal_spread(n0: FloatArray, n1: FloatArray, n2: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``w = max|Nₖ − C| / min|N|`` over each triangle, and the centroid's unit normal.

    ``n0, n1, n2``: (3, T) corner normals. ``min|N|`` is bounded below two ways, and the
    larger is used: ``|C| − max|Dₖ|`` (triangle inequality) and
    ``√(|C|² + 2·min(0, minₖ C·Dₖ))`` (``|C + D|² ≥ |C|² + 2C·D``, linear in ``D``). Where
    neither is positive, ``w`` is infinite.
    """
    c = (n0 + n1 + n2) / 3.0
    c_len2 = np.einsum("ij,ij->j", c, c)
    spread = np.zeros(c.shape[1])
    lowest = np.zeros(c.shape[1])
    for n in (n0, n1, n2):
        d = n - c
        spread = np.maximum(spread, np.sqrt(np.einsum("ij,ij->j", d, d)))
        lowest = np.minimum(lowest, np.einsum("ij,ij->j", c, d))
    c_len = np.sqrt(c_len2)
    r_min = np.maximum(c_len - spread, np.sqrt(np.maximum(c_len2 + 2.0 * lowest, 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(r_min > 0.0, spread / np.where(r_min > 0.0, r_min, 1.0), np.inf)
    return w, c / np.where(c_len > 0.0, c_len, 1.0)


@dataclass(frozen=True, eq=False)
class Held:
    """A unit vector toward a point (a light, the camera) that fast Phong holds at each
    triangle's centroid, and how it moves over the triangle: ``u(c + r) = u + J·r + ρ``.

    ``u`` is (3,) for a sun or an orthographic camera (then it does not move) or (3, T);
    ``distance`` (T,) from the centroid, None when constant. ``rho`` bounds ``|ρ|`` and
    ``moved`` bounds ``|u(c + r) − u|`` (at most 2).
    """

    u: FloatArray
    distance: FloatArray | None = None
    rho: FloatArray | float = 0.0
    moved: FloatArray | float = 0.0

    @classmethod
    def toward(cls, point, centroid: FloatArray, radius: FloatArray) -> Held:
        u, distance = cm_unit(np.asarray(point, np.float64)[:, None] - centroid)
        near = distance - radius
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(near > 0.0, radius / np.where(near > 0.0, near, 1.0), np.inf)
            first = radius / np.where(distance > 0.0, distance, 1.0)
        rho = ratio * ratio / math.sqrt(2.0)
        moved = np.minimum(np.minimum(first + rho, ratio), 2.0)
        return cls(u, distance, rho, moved)

    @classmethod
    def fixed(cls, u) -> Held:
        return cls(cm_unit(np.asarray(u, np.float64))[0])

    def jacobian(self, a: FloatArray) -> FloatArray | float:
        """``J·a`` for (3, T) vectors ``a`` (``J`` is symmetric, so ``(J·a)·r = a·(J·r)``)."""
        if self.distance is None:
            return 0.0
        return -(a - cm_dot(self.u, a) * self.u) / self.distance


def corner_extent(b: FloatArray | float, offsets: list[FloatArray]) -> FloatArray | float:
    """``max |b·r|`` over the triangle, for the corners' offsets ``r`` from the centroid: a
    linear function's largest magnitude on a triangle is at a corner."""
    if np.isscalar(b):
        return 0.0
    return np.max([np.abs(np.einsum("ij,ij->j", b, r)) for r in offsets], axis=0)


def corner_range(b: FloatArray | float, offsets: list[FloatArray]) -> tuple[FloatArray | float, FloatArray | float]:
    """The smallest and largest ``b·r`` over the triangle (at its corners)."""
    if np.isscalar(b):
        return 0.0, 0.0
    values = [np.einsum("ij,ij->j", b, r) for r in offsets]
    return np.min(values, axis=0), np.max(values, axis=0)


def fast_phong_error_bounds(
    corner_normals: tuple[FloatArray, FloatArray, FloatArray],
    corner_points: tuple[FloatArray, FloatArray, FloatArray],
    triangle_material: IntArray,
    materials: Materials,
    lighting: Lighting,
    diffuse_max: FloatArray | None = None,
) -> FloatArray:
    """(T,) upper bounds of ``|FAST_PHONG − PHONG|`` on each triangle, over its samples and
    channels (the module's docstring; docs/theory.md, "Fast Phong's error bound").

    ``corner_normals`` and ``corner_points``: per triangle corner, (3, T) unit normals and
    world positions. ``diffuse_max`` (M, 3): per material row, the largest ``Od`` a sample
    may have (a texture's largest value); the table's ``Od`` where not given.
    """
    # Infinite terms (normals that cancel, a light on the triangle) times zero ones give NaN:
    # the bound is then infinite, and the triangle is shaded by exact Phong.
    with np.errstate(invalid="ignore", over="ignore"):
        bound = _bounds(corner_normals, corner_points, triangle_material, materials, lighting, diffuse_max)
    return np.where(np.isnan(bound), np.inf, bound)


def _bounds(corner_normals, corner_points, triangle_material, materials, lighting, diffuse_max) -> FloatArray:
    n0, n1, n2 = (np.asarray(n, np.float64) for n in corner_normals)
    points = [np.asarray(p, np.float64) for p in corner_points]
    count = n0.shape[1]
    if not count or not lighting.lights:
        return np.zeros(count)
    w, unit_c = normal_spread(n0, n1, n2)
    taylor = TAYLOR_REMAINDER * w**3
    centroid = sum(points) / 3.0
    offsets = [p - centroid for p in points]
    radius = np.max([np.sqrt(np.einsum("ij,ij->j", r, r)) for r in offsets], axis=0)

    m = np.asarray(triangle_material, np.int64)
    od = (materials.diffuse if diffuse_max is None else np.maximum(diffuse_max, materials.diffuse))[m].T
    kd_od = materials.kd[m] * od  # (3, T)
    ks_os = materials.ks[m] * materials.specular[m].T
    shininess = np.maximum(materials.shininess[m], 1.0)
    specular_on = bool(np.any(materials.ks[np.unique(m)] > 0.0)) and lighting.viewer is not None
    if specular_on:
        viewer = lighting.viewer
        view = (Held.fixed(viewer.direction) if viewer.direction is not None
                else Held.toward(viewer.position, centroid, radius))
    total = np.zeros((3, count))
    for light in lighting.lights:
        held = Held.fixed(light.axis) if light.kind == "SUN" else Held.toward(light.position, centroid, radius)
        factor_change, factor_max = _factor(light, lighting, held, offsets, radius)
        n_l = cm_dot(held.u, unit_c)
        # How far N̂·L moves with L on the triangle: the linear part exactly, the rest bounded.
        light_shift = corner_extent(held.jacobian(unit_c), offsets) + w * held.moved + held.rho
        reach = n_l + w + np.maximum(light_shift, taylor)  # N̂·L can be no larger anywhere, for either model
        diffuse_top = np.clip(reach, 0.0, 1.0)
        diffuse_error = np.minimum(taylor + light_shift, diffuse_top)
        highlight = np.zeros(count)
        highlight_error = np.zeros(count)
        if specular_on:
            highlight, highlight_error = _specular(
                materials.specular_model[m], shininess, unit_c, held, view, offsets, w, taylor
            )
            # Where N̂·L may change sign the highlight may be cut by one model and not the other.
            may_cut = np.abs(n_l) <= w + np.maximum(light_shift, taylor)
            highlight_error = np.where(may_cut, highlight, highlight_error)
            unlit = reach <= 0.0
            highlight = np.where(unlit, 0.0, highlight)
            highlight_error = np.where(unlit, 0.0, highlight_error)
        il = np.asarray(light.color, np.float64)[:, None]
        term = factor_change * (kd_od * diffuse_top + ks_os * highlight)
        term += factor_max * (kd_od * diffuse_error + ks_os * highlight_error)
        total += il * term
    return np.max(total, axis=0)


def _factor(light, lighting: Lighting, held: Held, offsets: list[FloatArray], radius: FloatArray):
    """How far ``f_att·S`` may move on the triangle from its value at the centroid (where
    fast Phong holds it), and its largest value there."""
    if held.distance is None:
        return 0.0, 1.0
    d = held.distance
    # d(c + r) = |q − c − r| lies in d − u·r + [0, R²/(2(d − R))] (|x| is convex, its Hessian ≤ 1/|x|).
    low, high = corner_range(-held.u, offsets)
    near = d - radius
    with np.errstate(divide="ignore", invalid="ignore"):
        curve = np.where(near > 0.0, radius * radius / (2.0 * np.where(near > 0.0, near, 1.0)), np.inf)
    d_low = np.maximum(np.maximum(d + low, d - radius), 0.0)
    d_high = np.minimum(d + high + curve, d + radius)
    c = lighting.attenuation
    f_mid, f_far, f_near = attenuation(d, c), attenuation(d_high, c), attenuation(d_low, c)
    if light.kind == "SPOT":
        axis = cm_unit(np.asarray(light.axis, np.float64))[0]
        cosine = axis @ held.u  # the cosine to the spot axis of the direction from the light
        # The cosine moves by axis·(J·r + ρ): its linear part exactly, at most by ``moved``.
        c_low, c_high = corner_range(held.jacobian(np.broadcast_to(axis[:, None], held.u.shape)), offsets)
        c_low = np.maximum(cosine + c_low - held.rho, cosine - held.moved)
        c_high = np.minimum(cosine + c_high + held.rho, cosine + held.moved)
        s_mid, s_low, s_high = (cone_of_cosine(x, light) for x in (cosine, c_low, c_high))
        f_mid, f_far, f_near = f_mid * s_mid, f_far * s_low, f_near * s_high
    return np.maximum(f_near - f_mid, f_mid - f_far), f_near


def _specular(model, shininess, unit_c, light: Held, view: Held, offsets, w, taylor):
    """The highlight's largest value ``mⁿ`` on the triangle and the bound of its error."""
    shape = unit_c.shape
    l, v = (np.broadcast_to(h.u if h.u.ndim == 2 else h.u[:, None], shape) for h in (light, view))
    n_l, n_v, l_v = (np.einsum("ij,ij->j", a, b) for a, b in ((unit_c, l), (unit_c, v), (l, v)))
    moved_l, moved_v = light.moved, view.moved
    # PHONG: R·V = 2(N̂·L)(N̂·V) − L·V. Moving L and V at N̂ fixed, its linear part is
    # (J_V·R_L + J_L·R_V)·r, with R_L, R_V the mirror directions of L and V (unit).
    mirror_l, mirror_v = 2.0 * n_l * unit_c - l, 2.0 * n_v * unit_c - v
    linear = corner_extent(_add(view.jacobian(mirror_l), light.jacobian(mirror_v)), offsets)
    phong_shift = linear + 4.0 * w * (moved_l + moved_v) + light.rho + view.rho + 3.0 * moved_l * moved_v
    phong_error = 2.0 * taylor * (2.0 + taylor) + phong_shift
    phong_top = 2.0 * n_l * n_v - l_v + 4.0 * w + phong_error
    # BLINN: N̂·H, H = S/|S|, S = L + V; H moves by J_H·ΔS + ρ_H.
    half, sigma = cm_unit(l + v)
    moved_s = moved_l + moved_v
    slack = sigma - moved_s
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_sigma = np.where(sigma > 0.0, 1.0 / np.where(sigma > 0.0, sigma, 1.0), np.inf)
        moved_h = np.where(slack > 0.0, np.minimum(moved_s / np.where(slack > 0.0, slack, 1.0), 2.0), 2.0)
        rho_h = np.where(slack > 0.0, moved_h * moved_h / math.sqrt(2.0), np.inf)
        j_h_n = (unit_c - cm_dot(half, unit_c) * half) * inv_sigma  # J_H·N̂
    linear = corner_extent(_add(light.jacobian(j_h_n), view.jacobian(j_h_n)), offsets)
    blinn_shift = np.minimum(linear + inv_sigma * (light.rho + view.rho) + rho_h + w * moved_h, 2.0)
    blinn_error = taylor + blinn_shift
    blinn_top = np.einsum("ij,ij->j", unit_c, half) + w + blinn_error
    blinn = model == _BLINN
    error = np.where(blinn, blinn_error, phong_error)
    top = np.clip(np.where(blinn, blinn_top, phong_top), 0.0, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        highlight = top**shininess
        slope = shininess * top ** (shininess - 1.0)
    return highlight, np.minimum(highlight, slope * error)


def _add(a, b):
    """Sum of two ``Held.jacobian`` results (either may be the scalar 0)."""
    return a + b
