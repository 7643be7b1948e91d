"""What fast Phong holds at a triangle's centroid, and how far it can move over the triangle.

The pieces of fast Phong's error bound (``taylor_error.py``; docs/theory.md, "Fast Phong's
error bound") that the bound's parts share: the light factors' intervals
(``lighting.LIGHT_FACTORS``) and the specular models' cosine bounds (``specular.py``) are
written with them, one beside each entry, so that a new entry brings its own.

Everything is per triangle, channel-major: a vector quantity enters through its dot
products with the corners' offsets ``rₖ`` from the centroid (``Σ rₖ = 0``, so two are formed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mesh import FloatArray
from .vectors import cm_unit


def dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot products of (3,) or (3, T) vectors, written out: ``a @ b`` would call BLAS, whose
    threads cost more than the sum itself on these sizes (measured on a busy machine)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def along(u: FloatArray, offsets: list[FloatArray]) -> list[FloatArray]:
    """``u·rₖ`` for the three corners (``r₂ = −r₀ − r₁``); ``u`` (3,) or (3, T)."""
    first = [dot(u, r) for r in offsets[:2]]
    return [*first, -(first[0] + first[1])]


def extent(*parts: list[FloatArray] | None) -> FloatArray | float:
    """``maxₖ |Σ partsₖ|``: a linear function's largest magnitude on a triangle is at a corner."""
    parts = [p for p in parts if p is not None]
    if not parts:
        return 0.0
    return np.max([np.abs(sum(values)) for values in zip(*parts, strict=True)], axis=0)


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
        return cls(u, along(u, offsets), distance, inv_d, rho, moved)

    @classmethod
    def fixed(cls, u, offsets: list[FloatArray]) -> Held:
        u = cm_unit(np.asarray(u, np.float64))[0]
        return cls(u, along(u, offsets))

    def linear(self, a_along: list[FloatArray], a_dot_u: FloatArray | float) -> list[FloatArray] | None:
        """``(J·a)·rₖ = −(a·rₖ − (a·u)(u·rₖ))/d`` at the three corners, from ``a·rₖ`` and
        ``a·u`` (``J`` is symmetric); None when ``u`` does not move."""
        if self.distance is None:
            return None
        return [-(a_r - a_dot_u * u_r) * self.inv_d for a_r, u_r in zip(a_along, self.along, strict=True)]


@dataclass(frozen=True, eq=False)
class Triangles:
    """One chunk of triangles as the bound sees them: the corners' offsets ``rₖ`` from the
    centroid and the largest ``|rₖ|`` (``radius``)."""

    centroid: FloatArray  # (3, T)
    offsets: list[FloatArray]  # three (3, T)
    radius: FloatArray  # (T,)

    @classmethod
    def of(cls, points: list[FloatArray]) -> Triangles:
        centroid = (points[0] + points[1] + points[2]) / 3.0
        offsets = [p - centroid for p in points]
        radius = np.sqrt(np.max([np.einsum("ij,ij->j", r, r) for r in offsets], axis=0))
        return cls(centroid, offsets, radius)

    def held(self, point=None, direction=None) -> Held:
        """The unit vector toward ``point``, or the fixed ``direction``, held at the centroids."""
        if direction is not None:
            return Held.fixed(direction, self.offsets)
        return Held.toward(point, self.centroid, self.offsets, self.radius)


@dataclass(frozen=True, eq=False)
class Highlight:
    """What a specular model's cosine bound knows of a chunk of triangles under one light:
    the held ``L`` and ``V``, ``N̂·rₖ`` of the centroid's unit normal, ``N̂·L`` and ``N̂·V``
    there, the normals' spread ``w`` and the Taylor remainder ``e_T`` of every polynomial."""

    light: Held
    view: Held
    normal_along: list[FloatArray]
    n_l: FloatArray
    n_v: FloatArray
    spread: FloatArray
    taylor: FloatArray
