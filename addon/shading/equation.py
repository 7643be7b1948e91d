"""The illumination equation's one sum: its terms, what a shading pass returns, and the accumulator.

docs/theory.md, "The illumination equation" (FvDFH eq. 16.15, with eq. 16.24's shadow
factor and the ambient occlusion of the spec's "Beyond the notes")::

    I = ka·Od·Ia·A + Σ_lights F_l·Il·( kd·Od·max(N·L, 0) + ks·Os·spec ),   F_l = f_att·S·V_l

Written as a sum of :data:`TERMS`, each a material weight ``W_t`` (``ka·Od``, ``kd·Od``,
``ks·Os``) times the light it receives, ``E_ambient = Ia·A`` and, for the per-light terms,
``E_t = Σ_l Il·x_{t,l}`` with ``x_diffuse = F_l·max(N·L, 0)`` and ``x_specular = F_l·spec``::

    I = Σ_t W_t ⊙ E_t

Every evaluation of the equation fills one :class:`Accumulator` with its ``x``: the exact one
(``illumination.py``) with exact dot products, fast Phong's (``taylor.py``) with the Taylor
polynomials and the factors held at the centroid, and fast Phong's error bound
(``taylor_error.py``) with bounds of ``|x_fast − x_exact|`` (the sum is linear in the ``x`` with
non-negative weights, so the same sum bounds the colours' difference). The per-light
factors ``F_l`` are ``lighting.LIGHT_FACTORS``; the terms are here.

:class:`Outputs` says what a pass returns: one colour per group of terms, each group the
sum of its terms (the full illumination is the one group of all three; split terms are
one group each). A pass computes each term once, whatever the groups.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from . import specular as specular_models
from .held import Held, Highlight
from .mesh import FloatArray
from .specular import Dots
from .vectors import cm_matvec


@dataclass(frozen=True, eq=False)
class Coefficients:
    """The material coefficients at the points a pass evaluates (or of the triangles fast
    Phong sets up), as a term's weight reads them: ``ka, kd, ks`` (n,) or (1,); ``od``, ``os``
    (3, n) or (3, 1)."""

    ka: FloatArray
    kd: FloatArray
    ks: FloatArray
    od: FloatArray
    os: FloatArray


@dataclass(frozen=True, eq=False)
class TermInputs:
    """What a per-light term may read at the points besides the dot products: each point's
    shininess and specular model (``model``: its index, or one for all; ``models``: those in use)."""

    shininess: FloatArray | float
    model: np.ndarray | float
    models: np.ndarray


@dataclass(frozen=True, eq=False)
class TriangleLight:
    """What a per-light term's fast-Phong bound knows of a chunk of triangles under one light
    (taylor_error.py): the held light and viewer (``view`` None without a specular term),
    ``N̂·rₖ`` of the centroid's unit normal, ``N̂·L`` and ``N̂·V`` there, the normals' spread
    ``w``, the Taylor remainder ``e_T`` of every polynomial, how far ``N̂·L`` moves with ``L``
    (``light_shift``) and the largest ``N̂·L`` either model may have (``reach``)."""

    light: Held
    view: Held | None
    normal_along: list[FloatArray]
    n_l: FloatArray
    n_v: FloatArray | None
    spread: FloatArray
    taylor: FloatArray
    light_shift: FloatArray
    reach: FloatArray

    def highlight(self) -> Highlight:
        return Highlight(self.light, self.view, self.normal_along, self.n_l, self.n_v, self.spread, self.taylor)


@dataclass(frozen=True, eq=False)
class TriangleMaterials:
    """Per triangle of a chunk, what a term's bound reads of its material: ``ks``, the
    shininess and the specular model (index), and the models the rows in use have."""

    ks: FloatArray
    shininess: FloatArray
    model: np.ndarray
    models: tuple[int, ...]


@dataclass(frozen=True)
class Term:
    """One term of the equation, carrying everything its consumers need (no evaluation names one).

    ``weight(c)``: its material weight ``W_t`` from the :class:`Coefficients`. A term summed
    over the lights has ``value(dots, inputs, out)``: ``x_{t,l}`` before ``F_l``, written into
    ``out``, from the dot products of the exact equation or of fast Phong's polynomials
    (``specular.Dots``), with ``uses(inputs)`` the dot products it reads; and ``bound(light,
    materials)``: per triangle ``(x_max, e_x)``, the largest ``x`` either model may have and
    the bound of fast Phong's difference from exact Phong (taylor_error.py). A term that is not
    has ``light(lighting)``, the light it receives ((3, 1): ``Ia``), times each point's given
    factor ``given(factors)`` (ambient occlusion's ``A``). ``needs_viewer``: its value reads ``V``.
    ``alone``: not a part of ``I`` (see the field).
    """

    id: str
    label: str
    description: str
    formula: str
    weight: Callable[[Coefficients], FloatArray]
    value: Callable[[Dots, TermInputs, FloatArray], FloatArray] | None = None
    uses: Callable[[TermInputs], frozenset[str]] = lambda inputs: frozenset()
    bound: Callable[[TriangleLight, TriangleMaterials], tuple[FloatArray, FloatArray]] | None = None
    light: Callable[[object], FloatArray] | None = None
    given: Callable[[object], FloatArray | None] = lambda factors: None
    needs_viewer: bool = False
    # A term of its own, not a part of the illumination I (ambient occlusion's A): the full
    # bake leaves it out, and it is baked alone, split or packed, never added to others.
    alone: bool = False

    @property
    def per_light(self) -> bool:
        return self.value is not None


def _diffuse(dots: Dots, inputs: TermInputs, out: FloatArray) -> FloatArray:
    """``max(N·L, 0)`` (clamped at 1 too: a polynomial may pass it; exact unit vectors only by rounding)."""
    return np.clip(dots.n_l, 0.0, 1.0, out=out)


def _diffuse_bound(light: TriangleLight, materials: TriangleMaterials) -> tuple[FloatArray, FloatArray]:
    """``N̂·L`` is within ``e_T`` of its polynomial and moves by ``light_shift`` with ``L``;
    clamped, neither model's exceeds ``clip(reach, 0, 1)``."""
    top = np.clip(light.reach, 0.0, 1.0)
    return top, np.minimum(light.taylor + light.light_shift, top)


def _specular(dots: Dots, inputs: TermInputs, out: FloatArray) -> FloatArray:
    return specular_models.specular(dots, inputs.model, inputs.models, inputs.shininess, out)


def _specular_uses(inputs: TermInputs) -> frozenset[str]:
    return specular_models.uses(inputs.models)


def _specular_bound(light: TriangleLight, materials: TriangleMaterials) -> tuple[FloatArray, FloatArray]:
    """Each triangle's specular model's bound of its cosine, then its lobe's (specular.py).
    Where ``N̂·L`` may change sign the highlight may be cut at the terminator by one model and
    not the other: the error is then the highlight's largest value; where it is ≤ 0
    everywhere neither model has one. A model without a bound gets an infinite one on its
    shiny triangles: exact Phong shades them."""
    registry = specular_models.SPECULAR_MODELS
    highlight = light.highlight()
    top = error = None
    for index in materials.models:
        model = registry[index]
        if model.bound is None:
            continue
        mine_top, mine_error = model.lobe.bound(*model.bound(highlight), materials.shininess)
        if top is None:
            top, error = mine_top, mine_error
        else:
            mine = materials.model == index
            top, error = np.where(mine, mine_top, top), np.where(mine, mine_error, error)
    if top is None:
        top = error = np.zeros_like(light.n_l)
    may_cut = np.abs(light.n_l) <= light.spread + np.maximum(light.light_shift, light.taylor)
    unlit = light.reach <= 0.0
    error = np.where(unlit, 0.0, np.where(may_cut, top, error))
    top = np.where(unlit, 0.0, top)
    unbounded = [i for i in materials.models if registry[i].bound is None]
    if unbounded:
        exact = np.isin(materials.model, unbounded) & (materials.ks > 0.0)
        top, error = np.where(exact, np.inf, top), np.where(exact, np.inf, error)
    return top, error


TERMS: tuple[Term, ...] = (
    Term("AMBIENT", "Ambient", "The ambient light the surface reflects: ka·Od·Ia", "ka·Od·Ia",
         weight=lambda c: c.ka * c.od, light=lambda lighting: np.asarray(lighting.ambient, np.float64)[:, None],
         given=lambda factors: factors.ambient),
    Term("DIFFUSE", "Diffuse", "Each light's diffuse reflection: f_att·S·Il·kd·Od·max(N·L, 0)",
         "Σ f_att·S·Il·kd·Od·(N·L)", weight=lambda c: c.kd * c.od, value=_diffuse, bound=_diffuse_bound),
    Term("SPECULAR", "Specular", "Each light's highlight: f_att·S·Il·ks·Os·spec", "Σ f_att·S·Il·ks·Os·spec",
         weight=lambda c: c.ks * c.os, value=_specular, uses=_specular_uses, bound=_specular_bound,
         needs_viewer=True),
    Term("OCCLUSION", "Occlusion", "The unoccluded share A of the hemisphere about N (ambient occlusion), alone",
         "A", weight=lambda c: np.ones((3, 1)), light=lambda lighting: np.ones((3, 1)),
         given=lambda factors: factors.occlusion, alone=True),
)
TERM_IDS: tuple[str, ...] = tuple(t.id for t in TERMS)
# The terms of the illumination I, whose sum the full bake holds.
EQUATION_TERMS: tuple[str, ...] = tuple(t.id for t in TERMS if not t.alone)
_BY_ID = {t.id: t for t in TERMS}


def needs_viewer(outputs: Outputs, materials, rows, lighting) -> bool:
    """True when ``outputs`` hold a term that reads ``V`` (the specular term) and a material in
    use (of ``rows``, or any) has a specular term under a light."""
    return any(t.needs_viewer for t in TERMS if t.id in outputs) and lighting.needs_viewer(materials, rows)


def term(term_id: str) -> Term:
    try:
        return _BY_ID[term_id]
    except KeyError:
        raise ValueError(f"unknown term {term_id!r}: one of {', '.join(TERM_IDS)}") from None


@dataclass(frozen=True)
class Outputs:
    """What one shading pass returns: ``groups`` of terms, one RGB colour each (the group's
    sum), side by side: a pass returns (N, 3·len(groups)) values, group ``g`` in columns
    ``3g … 3g+2``. Each group's terms are kept in the registry's order."""

    groups: tuple[tuple[str, ...], ...] = (EQUATION_TERMS,)

    def __post_init__(self) -> None:
        if not self.groups:
            raise ValueError("a shading pass returns at least one group of terms")
        groups = []
        for group in self.groups:
            ids = set(group)
            for term_id in ids:
                term(term_id)
            if not ids:
                raise ValueError("a group of terms is empty")
            alone = [t for t in ids if term(t).alone]
            if alone and len(ids) > 1:
                raise ValueError(f"the {term(alone[0]).label} term is not a part of the illumination: it goes in a "
                                 "group of its own")
            groups.append(tuple(t for t in TERM_IDS if t in ids))
        object.__setattr__(self, "groups", tuple(groups))

    @classmethod
    def choose(cls, terms: Iterable[str], split: bool = False) -> Outputs:
        """The chosen ``terms`` added up, or (``split``) each on its own."""
        chosen = tuple(t for t in TERM_IDS if t in set(terms))
        if not chosen:
            raise ValueError("choose at least one term")
        return cls(tuple((t,) for t in chosen) if split else (chosen,))

    @property
    def width(self) -> int:
        return 3 * len(self.groups)

    @property
    def terms(self) -> frozenset[str]:
        """Every term some group needs: the pass computes these, each once."""
        return frozenset(t for group in self.groups for t in group)

    def __contains__(self, term_id: str) -> bool:
        return term_id in self.terms

    def columns(self, index: int) -> slice:
        """Group ``index``'s three columns of a pass's (N, 3·groups) values."""
        return slice(3 * index, 3 * index + 3)


FULL = Outputs()


class Accumulator:
    """``Σ_t W_t ⊙ E_t`` for each group of ``outputs``, over ``count`` evaluation points.

    ``weights`` maps each term the outputs need to its material weight: (3, 1) when every
    point has the same, else (3, count). Contributions come per term, and each is added to
    every group that holds the term (computed once however many groups do). A group that
    nothing was added to is zero.
    """

    def __init__(self, outputs: Outputs, count: int, weights: Mapping[str, FloatArray]):
        self.outputs = outputs
        self.count = count
        self.weights = weights
        self._sums: list[FloatArray | None] = [None] * len(outputs.groups)
        self._holding = {t: [g for g, group in enumerate(outputs.groups) if t in group] for t in outputs.terms}

    def needs(self, term_id: str) -> bool:
        return term_id in self._holding

    def _add(self, term_id: str, value: FloatArray, fresh: bool = True) -> None:
        """``value`` ((3, count) or (3, 1)) into every group holding the term; a ``fresh``
        array may become a group's sum itself."""
        for k, g in enumerate(self._holding.get(term_id, ())):
            total = self._sums[g]
            if total is not None:
                total += value
            elif fresh and k == 0 and value.shape == (3, self.count):
                self._sums[g] = value  # the first contribution starts the group's sum: taken, not copied
            else:
                total = self._sums[g] = np.empty((3, self.count))
                total[:] = value

    def unlit(self, term_id: str, light: FloatArray | None, factor: FloatArray | None = None) -> None:
        """A term not summed over the lights: ``W_t ⊙ E_t`` with ``E_t`` the light it receives
        (the ambient term's ``Ia``), times each point's given factor when there is one (``A``);
        ``light`` None: the weight holds it already."""
        if not self.needs(term_id):
            return
        value = self.weights[term_id] if light is None else self.weights[term_id] * light
        if factor is not None:
            value = value * factor
        self._add(term_id, value, fresh=light is not None or factor is not None)

    def light(self, term_id: str, x: FloatArray, color: FloatArray) -> None:
        """One light's share of a per-light term: ``x ⊙ (W_t·Il)``, ``x`` one number per point."""
        if self.needs(term_id):
            self._add(term_id, x * (self.weights[term_id] * color))

    def lights(self, rows: FloatArray, terms: Mapping[str, slice], colors: FloatArray) -> None:
        """Every light's share of the per-light terms at once: ``rows[terms[t]]`` holds
        ``x_{t,l}`` of each light ``l`` (one row each), ``colors`` the lights' ``Il`` (3, L).

        ``E_t = Il·x_t`` is one small matrix product per term; a group whose weights are all
        one column (one material) takes its per-light terms in one product, ``[Il·W_d | Il·W_s]``
        times the rows stacked (they must then be consecutive in ``rows``).
        """
        for g, group in enumerate(self.outputs.groups):
            wanted = [t for t in group if t in terms]
            if not wanted:
                continue
            constant = all(self.weights[t].shape[1] == 1 for t in wanted)
            parts = [terms[t] for t in wanted]
            consecutive = all(a.stop == b.start for a, b in zip(parts, parts[1:], strict=False))
            if constant and consecutive:
                matrix = np.concatenate([colors * self.weights[t] for t in wanted], axis=1)
                self._add_to(g, cm_matvec(matrix, rows[parts[0].start:parts[-1].stop]))
                continue
            for t in wanted:
                light = cm_matvec(colors, rows[terms[t]])
                light *= self.weights[t]
                self._add_to(g, light)

    def _add_to(self, g: int, value: FloatArray) -> None:
        total = self._sums[g]
        if total is None:
            self._sums[g] = value  # a fresh (3, count) array: taken, not copied
        else:
            total += value

    def result(self) -> FloatArray:
        """(3·groups, count) float64: the groups' colours, one after the other (one group's
        own sum, not a copy)."""
        if len(self._sums) == 1 and self._sums[0] is not None:
            return self._sums[0]
        out = np.empty((self.outputs.width, self.count))
        for g, total in enumerate(self._sums):
            out[3 * g:3 * g + 3] = 0.0 if total is None else total
        return out
