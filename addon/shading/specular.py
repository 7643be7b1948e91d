"""The specular models: how the highlight's cosine is measured (docs/theory.md, "The
illumination equation").

Each model is one function of the dot products at a sample, so the exact evaluation
(``illumination.py``) and fast Phong's Taylor polynomials (``taylor.py``) share it: the
first hands it dot products of exact unit vectors, the second its polynomials.

    PHONG  spec = max(R·V, 0)^n,  R·V = 2(N·L)(N·V) − L·V   (R = 2(N·L)N − L, never formed)
    BLINN  spec = max(N·H, 0)^n,  H = normalize(L + V)

A new specular model is one entry of :data:`SPECULAR_MODELS` (and its tests); the UI's
enum, the material table's integer column and fast Phong's set-up are derived from it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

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
class SpecularModel:
    """One way of measuring the highlight's cosine.

    ``uses`` names the methods of :class:`Dots` that ``cosine`` calls, so fast Phong
    builds only the polynomials a material in use needs. ``cosine`` returns a new array:
    the caller clamps it in place (``N·L`` itself is still needed afterwards).
    """

    id: str
    label: str
    description: str
    formula: str  # as the material panel shows it
    cosine: Callable[[Dots], FloatArray]
    uses: frozenset[str]


def _phong(dots: Dots) -> FloatArray:
    """``R·V = 2(N·L)(N·V) − L·V``: the mirror direction without forming R."""
    cosine = dots.n_l * dots.n_v()
    cosine *= 2.0
    cosine -= dots.l_v()
    return cosine


def _blinn(dots: Dots) -> FloatArray:
    """``N·H`` with the half-way vector ``H = normalize(L + V)``."""
    return dots.n_h()


SPECULAR_MODELS: tuple[SpecularModel, ...] = (
    SpecularModel(
        "PHONG", "Phong", "Specular (R·V)^n, with R the mirror direction of L (the notes' model)",
        "spec = (R·V)^n", _phong, frozenset({"n_v", "l_v"}),
    ),
    SpecularModel(
        "BLINN", "Blinn", "Specular (N·H)^n, with H the half-way vector of L and V",
        "spec = (N·H)^n", _blinn, frozenset({"n_h"}),
    ),
)
SPECULAR_IDS: tuple[str, ...] = tuple(m.id for m in SPECULAR_MODELS)


def specular_index(model_id: str) -> int:
    """The model's row in :data:`SPECULAR_MODELS`: the integer stored in a material table."""
    try:
        return SPECULAR_IDS.index(model_id)
    except ValueError:
        raise ValueError(f"unknown specular model {model_id!r}") from None


def specular_cosine(dots: Dots, column: np.ndarray, in_use: np.ndarray) -> FloatArray:
    """The highlight's cosine of every sample, by each sample's specular model.

    ``column`` holds each sample's model index (or one index for all); ``in_use`` the
    distinct indices among them. With one model in use there is no per-sample choice.
    """
    cosine = None
    for index in in_use:
        value = SPECULAR_MODELS[int(index)].cosine(dots)
        cosine = value if cosine is None else np.where(column == index, value, cosine)
    return cosine


def uses(in_use) -> frozenset[str]:
    """The dot products the models ``in_use`` (indices) ask for."""
    return frozenset().union(*(SPECULAR_MODELS[int(i)].uses for i in in_use))
