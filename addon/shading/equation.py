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

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from .mesh import FloatArray
from .vectors import cm_matvec


@dataclass(frozen=True)
class Term:
    """One term of the equation: its name in the UI and whether it is summed over the lights."""

    id: str
    label: str
    description: str
    formula: str
    per_light: bool


TERMS: tuple[Term, ...] = (
    Term("AMBIENT", "Ambient", "The ambient light the surface reflects: ka·Od·Ia", "ka·Od·Ia", False),
    Term("DIFFUSE", "Diffuse", "Each light's diffuse reflection: f_att·S·Il·kd·Od·max(N·L, 0)",
         "Σ f_att·S·Il·kd·Od·(N·L)", True),
    Term("SPECULAR", "Specular", "Each light's highlight: f_att·S·Il·ks·Os·spec", "Σ f_att·S·Il·ks·Os·spec", True),
)
TERM_IDS: tuple[str, ...] = tuple(t.id for t in TERMS)
AMBIENT, DIFFUSE, SPECULAR = TERM_IDS
_BY_ID = {t.id: t for t in TERMS}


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

    groups: tuple[tuple[str, ...], ...] = (TERM_IDS,)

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

    def ambient(self, light: FloatArray | None, factor: FloatArray | None = None) -> None:
        """The ambient term, ``W_ambient ⊙ Ia`` (times each point's ``A`` when given);
        ``light`` None: the weight holds ``Ia`` already."""
        if not self.needs("AMBIENT"):
            return
        value = self.weights["AMBIENT"] if light is None else self.weights["AMBIENT"] * light
        if factor is not None:
            value = value * factor
        self._add("AMBIENT", value, fresh=light is not None or factor is not None)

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
