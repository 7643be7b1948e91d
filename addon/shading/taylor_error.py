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

from .illumination import Lighting, attenuation, cone_of_cosine, spot_cosine
from .materials import Materials, rows_in_use
from .mesh import FloatArray, IntArray
from .specular import specular_index
from .vectors import cm_unit

# The third derivative of K·cos θ(t) along a ray is at most √18·w³ (theory.md), so the
# second-order remainder is at most √18/6·w³ = w³/√2.
TAYLOR_REMAINDER = math.sqrt(18.0) / 6.0

_PHONG, _BLINN = specular_index("PHONG"), specular_index("BLINN")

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


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot products of (3,) or (3, T) vectors, written out: ``a @ b`` would call BLAS, whose
    threads cost more than the sum itself on these sizes (measured on a busy machine)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _along(u: FloatArray, offsets: list[FloatArray]) -> list[FloatArray]:
    """``u·rₖ`` for the three corners (``r₂ = −r₀ − r₁``); ``u`` (3,) or (3, T)."""
    first = [_dot(u, r) for r in offsets[:2]]
    return [*first, -(first[0] + first[1])]


@dataclass(frozen=True, eq=False)
class Held:
    """A unit vector toward a point (a light, the camera) that fast Phong holds at each
    triangle's centroid, and how it moves over the triangle: ``u(c + r) = u + J·r + ρ``,
    ``J = −(I − u·uᵀ)/d``.

    ``u`` is (3,) for a sun or an orthographic camera (then it does not move: ``inv_d`` 0)
    or (3, T). ``rho`` bounds ``|ρ|``, ``moved`` bounds ``|u(c + r) − u|`` (at most 2);
    ``along`` holds ``u·rₖ``.
    """

    u: FloatArray
    along: list[FloatArray]
    distance: FloatArray | None = None
    inv_d: FloatArray | float = 0.0
    rho: FloatArray | float = 0.0
    moved: FloatArray | float = 0.0

    @classmethod
    def toward(cls, point, centroid: FloatArray, offsets: list[FloatArray], radius: FloatArray) -> Held:
        u, distance = cm_unit(np.asarray(point, np.float64)[:, None] - centroid)
        near = distance - radius
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(near > 0.0, radius / np.where(near > 0.0, near, 1.0), np.inf)
            inv_d = np.where(distance > 0.0, 1.0 / np.where(distance > 0.0, distance, 1.0), np.inf)
        rho = ratio * ratio / math.sqrt(2.0)
        moved = np.minimum(np.minimum(radius * inv_d + rho, ratio), 2.0)
        return cls(u, _along(u, offsets), distance, inv_d, rho, moved)

    @classmethod
    def fixed(cls, u, offsets: list[FloatArray]) -> Held:
        u = cm_unit(np.asarray(u, np.float64))[0]
        return cls(u, _along(u, offsets))

    def linear(self, a_along: list[FloatArray], a_dot_u: FloatArray | float) -> list[FloatArray] | None:
        """``(J·a)·rₖ = −(a·rₖ − (a·u)(u·rₖ))/d`` at the three corners, from ``a·rₖ`` and
        ``a·u`` (``J`` is symmetric); None when ``u`` does not move."""
        if self.distance is None:
            return None
        return [-(a_r - a_dot_u * u_r) * self.inv_d for a_r, u_r in zip(a_along, self.along, strict=True)]


def _extent(*parts: list[FloatArray] | None) -> FloatArray | float:
    """``maxₖ |Σ partsₖ|``: a linear function's largest magnitude on a triangle is at a corner."""
    parts = [p for p in parts if p is not None]
    if not parts:
        return 0.0
    return np.max([np.abs(sum(values)) for values in zip(*parts, strict=True)], axis=0)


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
    material = np.asarray(triangle_material, np.int64).ravel()
    count = len(material)
    out = np.zeros(count)
    if not count or not lighting.lights:
        return out
    rows = rows_in_use(material, len(materials))
    od = materials.diffuse if diffuse_max is None else np.maximum(diffuse_max, materials.diffuse)
    table = _MaterialTerms(
        kd_od=materials.kd[:, None] * od, ks_os=materials.ks[:, None] * materials.specular,
        shininess=np.maximum(materials.shininess, 1.0), blinn=materials.specular_model == _BLINN,
        specular=bool(np.any(materials.ks[rows] > 0.0)) and lighting.viewer is not None,
        models=frozenset(np.unique(materials.specular_model[rows]).tolist()),
    )
    normals = [np.asarray(n, np.float64) for n in corner_normals]
    points = [np.asarray(p, np.float64) for p in corner_points]
    # Infinite terms (normals that cancel, a light on the triangle) times zero ones give NaN:
    # the bound is then infinite, and the triangle is shaded by exact Phong.
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        for start in range(0, count, CHUNK):
            part = slice(start, start + CHUNK)
            out[part] = _bounds([n[:, part] for n in normals], [p[:, part] for p in points], material[part],
                                table, lighting)
    return np.where(np.isnan(out), np.inf, out)


@dataclass(frozen=True, eq=False)
class _MaterialTerms:
    """Per material row: ``kd·Od`` and ``ks·Os`` (M, 3), ``n``, whether BLINN; and for the rows
    in use whether any has a specular term and which specular models they use."""

    kd_od: FloatArray
    ks_os: FloatArray
    shininess: FloatArray
    blinn: np.ndarray
    specular: bool
    models: frozenset


def _bounds(normals: list[FloatArray], points: list[FloatArray], material: IntArray, table: _MaterialTerms,
            lighting: Lighting) -> FloatArray:
    """The bounds of one chunk of triangles."""
    w, unit_c = normal_spread(*normals)
    taylor = TAYLOR_REMAINDER * w**3
    centroid = (points[0] + points[1] + points[2]) / 3.0
    offsets = [p - centroid for p in points]
    radius = np.sqrt(np.max([np.einsum("ij,ij->j", r, r) for r in offsets], axis=0))
    normal_along = _along(unit_c, offsets)
    kd_od, ks_os = table.kd_od[material].T, table.ks_os[material].T  # (3, t)
    view = None
    if table.specular:
        viewer = lighting.viewer
        view = (Held.fixed(viewer.direction, offsets) if viewer.direction is not None
                else Held.toward(viewer.position, centroid, offsets, radius))
        n_v = _dot(view.u, unit_c)
    total = np.zeros(kd_od.shape)
    for light in lighting.lights:
        held = (Held.fixed(light.axis, offsets) if light.kind == "SUN"
                else Held.toward(light.position, centroid, offsets, radius))
        factor_change, factor_max = _factor(light, lighting, held, offsets, radius)
        n_l = _dot(held.u, unit_c)
        # How far N̂·L moves with L on the triangle: the linear part exactly, the rest bounded.
        light_shift = _extent(held.linear(normal_along, n_l)) + w * held.moved + held.rho
        reach = n_l + w + np.maximum(light_shift, taylor)  # N̂·L can be no larger anywhere, for either model
        diffuse_top = np.clip(reach, 0.0, 1.0)
        diffuse_error = np.minimum(taylor + light_shift, diffuse_top)
        highlight = highlight_error = 0.0
        if view is not None:
            highlight, highlight_error = _specular(
                material, table, held, view, normal_along, n_l, n_v, w, taylor
            )
            # Where N̂·L may change sign the highlight may be cut by one model and not the other;
            # where it is ≤ 0 everywhere, neither model has one.
            may_cut = np.abs(n_l) <= w + np.maximum(light_shift, taylor)
            unlit = reach <= 0.0
            highlight_error = np.where(unlit, 0.0, np.where(may_cut, highlight, highlight_error))
            highlight = np.where(unlit, 0.0, highlight)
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
    step = [-a for a in held.along]
    near = d - radius
    curve = np.where(near > 0.0, radius * radius / (2.0 * np.where(near > 0.0, near, 1.0)), np.inf)
    d_low = np.maximum(np.maximum(d + np.min(step, axis=0), d - radius), 0.0)
    d_high = np.minimum(d + np.max(step, axis=0) + curve, d + radius)
    c = lighting.attenuation
    f_mid, f_far, f_near = attenuation(d, c), attenuation(d_high, c), attenuation(d_low, c)
    if light.kind == "SPOT" and light.spot_frame is not None:
        # A stretched cone: c = normalize(M⁻¹·L)_z. normalize(A·y) moves by at most
        # κ/|y| times y (κ = A's condition number), and |y| ≥ √(1 − δ²/4) on the chord
        # between two unit vectors δ apart.
        cosine = spot_cosine(held.u, light)
        kappa = np.linalg.cond(np.asarray(light.spot_frame, np.float64))
        reach = np.where(held.moved < 2.0, kappa * held.moved / np.sqrt(np.maximum(1.0 - held.moved**2 / 4.0, 1e-300)),
                         np.inf)
        c_low, c_high = cosine - reach, cosine + reach
        s_mid, s_low, s_high = (cone_of_cosine(x, light) for x in (cosine, c_low, c_high))
        f_mid, f_far, f_near = f_mid * s_mid, f_far * s_low, f_near * s_high
    elif light.kind == "SPOT":
        axis = cm_unit(np.asarray(light.axis, np.float64))[0]
        cosine = _dot(axis, held.u)  # the cosine to the spot axis of the direction from the light
        # It moves by axis·(J·r + ρ): the linear part exactly (at the corners), at most ``moved``.
        moves = held.linear(_along(axis, offsets), cosine)
        c_low = np.maximum(cosine + np.min(moves, axis=0) - held.rho, cosine - held.moved)
        c_high = np.minimum(cosine + np.max(moves, axis=0) + held.rho, cosine + held.moved)
        s_mid, s_low, s_high = (cone_of_cosine(x, light) for x in (cosine, c_low, c_high))
        f_mid, f_far, f_near = f_mid * s_mid, f_far * s_low, f_near * s_high
    return np.maximum(f_near - f_mid, f_mid - f_far), f_near


def _specular(material, table: _MaterialTerms, light: Held, view: Held, normal_along, n_l, n_v, w, taylor):
    """The highlight's largest value ``mⁿ`` on the triangle and the bound of its error."""
    l_v = _dot(light.u, view.u)
    moved_l, moved_v = light.moved, view.moved
    shininess = table.shininess[material]
    error = top = 0.0
    blinn = table.blinn[material]
    if _PHONG in table.models:
        # R·V = 2(N̂·L)(N̂·V) − L·V. Moving L and V at N̂ fixed, its linear part is
        # (J_V·R_L + J_L·R_V)·r, R_L = 2(N̂·L)N̂ − L and R_V the mirror directions (unit), and
        # V·R_L = L·R_V = R·V itself.
        x = 2.0 * n_l * n_v - l_v
        mirror_l = [2.0 * n_l * nr - lr for nr, lr in zip(normal_along, light.along, strict=True)]
        mirror_v = [2.0 * n_v * nr - vr for nr, vr in zip(normal_along, view.along, strict=True)]
        shift = _extent(view.linear(mirror_l, x), light.linear(mirror_v, x))
        shift = shift + 4.0 * w * (moved_l + moved_v) + light.rho + view.rho + 3.0 * moved_l * moved_v
        error = 2.0 * taylor * (2.0 + taylor) + shift
        top = x + 4.0 * w + error
    if _BLINN in table.models:
        # N̂·H, H = S/σ, S = L + V, σ = |S| = √(2 + 2L·V); H moves by J_H·ΔS + ρ_H with
        # J_H = (I − H·Hᵀ)/σ. y = J_H·N̂ enters through y·rₖ, y·L and y·V.
        sigma = np.sqrt(np.maximum(2.0 + 2.0 * l_v, 0.0))
        inv_sigma = np.where(sigma > 0.0, 1.0 / np.where(sigma > 0.0, sigma, 1.0), np.inf)
        n_h = (n_l + n_v) * inv_sigma
        h_l = h_v = (1.0 + l_v) * inv_sigma  # H·L = H·V
        y_along = [(nr - n_h * (lr + vr) * inv_sigma) * inv_sigma
                   for nr, lr, vr in zip(normal_along, light.along, view.along, strict=True)]
        y_l, y_v = (n_l - n_h * h_l) * inv_sigma, (n_v - n_h * h_v) * inv_sigma
        moved_s = moved_l + moved_v
        slack = sigma - moved_s
        moved_h = np.where(slack > 0.0, np.minimum(moved_s / np.where(slack > 0.0, slack, 1.0), 2.0), 2.0)
        rho_h = np.where(slack > 0.0, moved_h * moved_h / math.sqrt(2.0), np.inf)
        shift = _extent(light.linear(y_along, y_l), view.linear(y_along, y_v))
        shift = np.minimum(shift + inv_sigma * (light.rho + view.rho) + rho_h + w * moved_h, 2.0)
        blinn_error = taylor + shift
        blinn_top = n_h + w + blinn_error
        error = np.where(blinn, blinn_error, error)
        top = np.where(blinn, blinn_top, top)
    top = np.clip(top, 0.0, 1.0)
    highlight = top**shininess
    slope = shininess * top ** (shininess - 1.0)
    return highlight, np.minimum(highlight, slope * error)
