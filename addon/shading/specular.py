"""The specular models: how the highlight's cosine is measured, and the lobe that turns it
into ``spec`` (docs/theory.md, "The illumination equation").

Each model is one entry of :data:`SPECULAR_MODELS` carrying everything its consumers need
(pbrt-v4's BxDF: no consumer switches on a model):

- ``cosine``: one function of the dot products at a sample, so the exact evaluation
  (``illumination.py``) and fast Phong's Taylor polynomials (``taylor.py``) share it: the
  first hands it dot products of exact unit vectors, the second its polynomials;
- ``lobe``: the cosine to ``spec`` (the spec's: clamped to [0, 1], raised to ``n``, 0 where
  ``N·L ≤ 0``), with the bound of its change for a bounded change of the cosine;
- ``bound``: fast Phong's error bound of the cosine on a triangle (``taylor_error.py``). A
  model without one has its materials shaded by exact Phong wherever fast Phong is asked.

    PHONG  spec = max(R·V, 0)^n,  R·V = 2(N·L)(N·V) − L·V   (R = 2(N·L)N − L, never formed)
    BLINN  spec = max(N·H, 0)^n,  H = normalize(L + V)

A new specular model is one entry (and its tests, which loop over the registry); the UI's
enum, the material table's integer column, fast Phong's set-up and its bound are derived
from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .held import Highlight, dot, extent
from .mesh import FloatArray


class Dots(Protocol):
    """The dot products a specular model may ask for at a set of samples.

    ``n_l`` is ``N̂·L``; the others are computed only when a model asks for them.
    """

    n_l: FloatArray

    def n_v(self) -> FloatArray: ...

    def l_v(self) -> FloatArray | float: ...

    def n_h(self) -> FloatArray: ...


@dataclass(frozen=True)
class Lobe:
    """How a highlight's cosine becomes ``spec``, and how far ``spec`` can move.

    ``evaluate(cosine, shininess, n_dot_l, out)`` writes ``spec`` into ``out`` (it may
    overwrite ``cosine``). ``bound(top, error, shininess)``: given ``top``, an upper bound of
    the cosine on a triangle (for fast and exact Phong alike), and ``error``, a bound of the
    cosine's difference between them, the highlight's largest value and the bound of its
    difference."""

    id: str
    evaluate: Callable[[FloatArray, FloatArray | float, FloatArray, FloatArray], FloatArray]
    bound: Callable[[FloatArray, FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


# Integer exponents up to this are raised by repeated squaring: ⌊log₂ n⌋ squarings and a
# multiply per further set bit, each one pass (n = 32: five). np.power costs 34 ns an
# element here whatever the exponent (float64, numpy 1.26, AVX2: no SIMD pow), five
# squarings 3.6 ns; exp2(n·log₂ c) 57 ns (log2 and exp2 have no SIMD loop for float64 here
# either), so a fractional exponent keeps np.power: its fractional part alone would cost a
# full pow again (measured on 2^17 cosines). Each product rounds once: after k squarings
# the relative error is below 2^k·2^-53 (n = 10000: 1.5e-12), and rounding is monotone, so
# a larger cosine never gives a smaller power (the lobe's bound relies on it).
SQUARING_LIMIT = 1 << 14  # above the material property's largest shininess (10000)


def integer_exponent(shininess) -> int | None:
    """``n`` as an int when it is one number (a scalar, or an array of one value) and an
    integer no larger than :data:`SQUARING_LIMIT`; else None (np.power raises it)."""
    values = np.asarray(shininess)
    if values.size == 0:
        return None
    low, high = (float(values), float(values)) if values.ndim == 0 else (float(values.min()), float(values.max()))
    if low != high or not low.is_integer() or not 0.0 <= low <= SQUARING_LIMIT:
        return None
    return int(low)


def _clamped_power(cosine: FloatArray, shininess, n_dot_l: FloatArray, out: FloatArray) -> FloatArray:
    """``spec = min(max(cosine, 0), 1)^n``, and 0 where ``N·L ≤ 0`` (the spec's).

    An integer ``n`` (the default 32) is raised by repeated squaring (:func:`_square_up`) of the
    clamped cosine, zeroed where ``N·L ≤ 0``: nine passes against pow()'s 34 ns an element.
    Any other ``n`` takes pow() only where both cosines are positive: that mask is the clamp
    at 0, and it keeps zeros out of pow(), which takes a slow path on them."""
    np.minimum(cosine, 1.0, out=cosine)
    n = integer_exponent(shininess)
    if n is not None:
        np.fmax(cosine, 0.0, out=cosine)  # fmax: a NaN cosine becomes 0, as the mask below makes it
        np.copyto(cosine, 0.0, where=~(n_dot_l > 0.0))
        return _square_up(cosine, n, out)
    lit = n_dot_l > 0.0
    lit &= cosine > 0.0
    out.fill(0.0)
    return np.power(cosine, shininess, out=out, where=lit)


def _square_up(base: FloatArray, n: int, out: FloatArray) -> FloatArray:
    """``base ** n`` into ``out`` for an integer ``n ≥ 0``; ``base`` is used as scratch."""
    if np.may_share_memory(base, out):
        base = base.copy()
    if n == 0:
        out.fill(1.0)
        return out
    started = False
    while True:
        if n & 1:
            if started:
                out *= base
            else:
                np.copyto(out, base)
                started = True
        n >>= 1
        if not n:
            return out
        np.multiply(base, base, out=base)


def power_of(base: FloatArray, shininess) -> FloatArray:
    """``base ** shininess`` (a new array; ``base`` is left as it was): by repeated
    squaring where the exponent is one integer, else np.power."""
    n = integer_exponent(shininess)
    if n is None:
        return np.power(base, shininess)
    return _square_up(np.array(base, np.float64), n, np.empty(np.shape(base)))


def _clamped_power_bound(top: FloatArray, error: FloatArray, shininess: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``|xⁿ − yⁿ| ≤ n·mⁿ⁻¹·|x − y|`` with ``m`` an upper bound of both (clamped to [0, 1]),
    and never more than the highlight's largest value ``mⁿ`` (raised as the lobe raises the
    cosines, so that no sample's ``spec`` exceeds it by a rounding)."""
    top = np.clip(top, 0.0, 1.0)
    highlight = power_of(top, shininess)
    slope = shininess * power_of(top, np.asarray(shininess) - 1.0)
    return highlight, np.minimum(highlight, slope * error)


CLAMPED_POWER = Lobe("CLAMPED_POWER", _clamped_power, _clamped_power_bound)


@dataclass(frozen=True)
class SpecularModel:
    """One way of measuring the highlight's cosine, its lobe, and fast Phong's bound of it.

    ``uses`` names the methods of :class:`Dots` that ``cosine`` calls, so fast Phong
    builds only the polynomials a material in use needs. ``cosine`` returns a new array
    (the lobe may write into it; ``N·L`` itself is still needed afterwards).
    ``bound(highlight)``: per triangle, ``(top, error)`` of the cosine, an upper bound of it
    on the triangle and a bound of fast Phong's difference from exact Phong
    (docs/theory.md, "Fast Phong's error bound"); None: fast Phong shades this model's
    materials by exact Phong.
    """

    id: str
    label: str
    description: str
    formula: str  # as the material panel shows it
    cosine: Callable[[Dots], FloatArray]
    uses: frozenset[str]
    lobe: Lobe = CLAMPED_POWER
    bound: Callable[[Highlight], tuple[FloatArray, FloatArray]] | None = None


def _phong(dots: Dots) -> FloatArray:
    """``R·V = 2(N·L)(N·V) − L·V``: the mirror direction without forming R."""
    cosine = dots.n_l * dots.n_v()
    cosine *= 2.0
    cosine -= dots.l_v()
    return cosine


def _blinn(dots: Dots) -> FloatArray:
    """``N·H`` with the half-way vector ``H = normalize(L + V)``."""
    return dots.n_h()


def _phong_bound(h: Highlight) -> tuple[FloatArray, FloatArray]:
    """``R·V = 2(N̂·L)(N̂·V) − L·V``: each polynomial is within ``e_T``, so the product within
    ``2e_T(2 + e_T)``. Moving L and V at N̂ fixed, its linear part is
    ``(J_V·R_L + J_L·R_V)·r``, with ``R_L = 2(N̂·L)N̂ − L`` and ``R_V`` the mirror directions
    (unit), and ``V·R_L = L·R_V = R·V`` itself; the rest is bounded."""
    light, view, w = h.light, h.view, h.spread
    x = 2.0 * h.n_l * h.n_v - dot(light.u, view.u)
    mirror_l = [2.0 * h.n_l * nr - lr for nr, lr in zip(h.normal_along, light.along, strict=True)]
    mirror_v = [2.0 * h.n_v * nr - vr for nr, vr in zip(h.normal_along, view.along, strict=True)]
    shift = extent(view.linear(mirror_l, x), light.linear(mirror_v, x))
    shift = shift + 4.0 * w * (light.moved + view.moved) + light.rho + view.rho + 3.0 * light.moved * view.moved
    error = 2.0 * h.taylor * (2.0 + h.taylor) + shift
    return x + 4.0 * w + error, error


def _blinn_bound(h: Highlight) -> tuple[FloatArray, FloatArray]:
    """``N̂·H``, ``H = S/σ``, ``S = L + V``, ``σ = |S| = √(2 + 2L·V)``: within ``e_T`` of its
    polynomial, and ``H`` moves by ``J_H·ΔS + ρ_H`` with ``J_H = (I − H·Hᵀ)/σ``;
    ``y = J_H·N̂`` enters through ``y·rₖ``, ``y·L`` and ``y·V``."""
    light, view = h.light, h.view
    l_v = dot(light.u, view.u)
    sigma = np.sqrt(np.maximum(2.0 + 2.0 * l_v, 0.0))
    inv_sigma = np.where(sigma > 0.0, 1.0 / np.where(sigma > 0.0, sigma, 1.0), np.inf)
    n_h = (h.n_l + h.n_v) * inv_sigma
    h_l = h_v = (1.0 + l_v) * inv_sigma  # H·L = H·V
    y_along = [(nr - n_h * (lr + vr) * inv_sigma) * inv_sigma
               for nr, lr, vr in zip(h.normal_along, light.along, view.along, strict=True)]
    y_l, y_v = (h.n_l - n_h * h_l) * inv_sigma, (h.n_v - n_h * h_v) * inv_sigma
    moved_s = light.moved + view.moved
    slack = sigma - moved_s
    moved_h = np.where(slack > 0.0, np.minimum(moved_s / np.where(slack > 0.0, slack, 1.0), 2.0), 2.0)
    rho_h = np.where(slack > 0.0, moved_h * moved_h / math.sqrt(2.0), np.inf)
    shift = extent(light.linear(y_along, y_l), view.linear(y_along, y_v))
    shift = np.minimum(shift + inv_sigma * (light.rho + view.rho) + rho_h + h.spread * moved_h, 2.0)
    error = h.taylor + shift
    return n_h + h.spread + error, error


SPECULAR_MODELS: tuple[SpecularModel, ...] = (
    SpecularModel(
        "PHONG", "Phong", "Specular (R·V)^n, with R the mirror direction of L (the notes' model)",
        "spec = (R·V)^n", _phong, frozenset({"n_v", "l_v"}), bound=_phong_bound,
    ),
    SpecularModel(
        "BLINN", "Blinn", "Specular (N·H)^n, with H the half-way vector of L and V",
        "spec = (N·H)^n", _blinn, frozenset({"n_h"}), bound=_blinn_bound,
    ),
)
SPECULAR_IDS: tuple[str, ...] = tuple(m.id for m in SPECULAR_MODELS)


def specular_index(model_id: str) -> int:
    """The model's row in :data:`SPECULAR_MODELS`: the integer stored in a material table."""
    try:
        return SPECULAR_IDS.index(model_id)
    except ValueError:
        raise ValueError(f"unknown specular model {model_id!r}") from None


def specular(dots: Dots, column, in_use, shininess, out: FloatArray) -> FloatArray:
    """``spec`` of every sample, by each sample's specular model, written into ``out``.

    ``column`` holds each sample's model index (or one index for all); ``in_use`` the
    distinct indices among them. With one model in use there is no per-sample choice;
    models that share a lobe pick their cosines per sample and raise them once.
    """
    lobes: dict[str, list[int]] = {}
    for index in in_use:
        lobes.setdefault(SPECULAR_MODELS[int(index)].lobe.id, []).append(int(index))
    result = None
    for indices in lobes.values():
        cosine = None
        for index in indices:
            value = SPECULAR_MODELS[index].cosine(dots)
            cosine = value if cosine is None else np.where(column == index, value, cosine)
        lobe = SPECULAR_MODELS[indices[0]].lobe
        if result is None:
            result = lobe.evaluate(cosine, shininess, dots.n_l, out)
        else:
            mine = np.isin(column, indices)
            result = np.where(mine, lobe.evaluate(cosine, shininess, dots.n_l, np.empty_like(out)), result)
    if result is not out:
        out[...] = result
    return out


def uses(in_use) -> frozenset[str]:
    """The dot products the models ``in_use`` (indices) ask for."""
    return frozenset().union(*(SPECULAR_MODELS[int(i)].uses for i in in_use))
