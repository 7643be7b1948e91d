"""Materials: the coefficients of the illumination equation, as a table and per sample.

docs/theory.md, "The illumination equation": ``ka, kd, ks`` in [0, 1], shininess ``n`` ≥ 1,
diffuse colour ``Od``, specular colour ``Os`` and the specular model. Faces name a row of
a :class:`Materials` table; :class:`SampleMaterials` is what the equation takes: the
table and each sample's row (and, where a texture gives ``Od``, each sample's own).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .mesh import FloatArray, IntArray
from .specular import specular_index


@dataclass(frozen=True)
class Material:
    """One material's coefficients; the defaults are those of a face with no material."""

    ka: float = 0.2
    kd: float = 0.8
    ks: float = 0.5
    shininess: float = 32.0
    diffuse_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    specular_color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    specular_model: str = "PHONG"


@dataclass(frozen=True, eq=False)
class Materials:
    """A table of materials as columns; faces and samples refer to rows by index."""

    ka: FloatArray
    kd: FloatArray
    ks: FloatArray
    shininess: FloatArray
    diffuse: FloatArray  # (M, 3) Od
    specular: FloatArray  # (M, 3) Os
    specular_model: IntArray  # (M,) index into specular.SPECULAR_MODELS

    @classmethod
    def from_list(cls, materials: list[Material]) -> Materials:
        materials = list(materials) or [Material()]
        return cls(
            ka=np.array([m.ka for m in materials], np.float64),
            kd=np.array([m.kd for m in materials], np.float64),
            ks=np.array([m.ks for m in materials], np.float64),
            shininess=np.array([max(m.shininess, 1.0) for m in materials], np.float64),
            diffuse=np.array([m.diffuse_color for m in materials], np.float64).reshape(-1, 3),
            specular=np.array([m.specular_color for m in materials], np.float64).reshape(-1, 3),
            specular_model=np.array([specular_index(m.specular_model) for m in materials], np.int64),
        )

    def __len__(self) -> int:
        return len(self.ka)

    def light_only(self) -> Materials:
        """The same table with ``Od = Os = (1, 1, 1)``: the light reaching the surface, for
        engines that multiply vertex colours by their own albedo (the ``light_only`` option)."""
        return replace(self, diffuse=np.ones_like(self.diffuse), specular=np.ones_like(self.specular))

    def at(self, rows: IntArray, diffuse: FloatArray | None = None) -> SampleMaterials:
        """Each sample's material: row ``rows[k]`` of this table (and, if given, its own ``Od``)."""
        return SampleMaterials(self, np.asarray(rows, np.int64).ravel(), diffuse)

    def shiny(self, rows: IntArray | None = None) -> bool:
        """True when a material in use (all, or those of ``rows``) has a specular term."""
        ks = self.ks
        if rows is None or not np.any(ks > 0.0):
            return bool(np.any(ks > 0.0))
        return bool(np.any(ks[rows_in_use(rows, len(ks))] > 0.0))


def rows_in_use(rows: IntArray, count: int) -> IntArray:
    """The distinct rows (of ``count``) that ``rows`` names, ascending: by one comparison
    when every entry is the first one (one material: a million rows in 0.4 ms), else by
    counting (np.unique would sort them all: 10 ms a million)."""
    rows = np.asarray(rows, np.int64).ravel()
    if not len(rows):
        return rows
    if np.all(rows == rows[0]):
        return rows[:1].copy()
    return np.flatnonzero(np.bincount(rows, minlength=count))


@dataclass(frozen=True, eq=False)
class SampleMaterials:
    """The material of each of N samples: a row of ``table`` each.

    ``diffuse``, when given, is each sample's own ``Od`` (N, 3), in place of its row's
    (a texture's colour at the sample); the other coefficients are always the row's.
    """

    table: Materials
    rows: IntArray  # (N,)
    diffuse: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.diffuse is not None:
            diffuse = np.asarray(self.diffuse, np.float64).reshape(-1, 3)
            if len(diffuse) != len(self.rows):
                raise ValueError("per-sample diffuse colours must have one row per sample")
            object.__setattr__(self, "diffuse", diffuse)

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, part: slice) -> SampleMaterials:
        return SampleMaterials(self.table, self.rows[part], None if self.diffuse is None else self.diffuse[part])


# --- the specular coefficients of a Principled BSDF ------------------------------------------

MAX_SHININESS = 10000.0  # the material property's maximum


@dataclass(frozen=True)
class PrincipledSpecular:
    """``ks``, ``n`` and ``Os`` for a Principled BSDF (docs/theory.md, "From Principled BSDF")."""

    ks: float
    shininess: float
    specular_color: tuple[float, float, float]


def principled_specular(
    roughness: float,
    ior: float = 1.5,
    ior_level: float = 0.5,
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0),
    metallic: float = 0.0,
    base_color: tuple[float, float, float] = (0.8, 0.8, 0.8),
    specular_model: str = "PHONG",
) -> PrincipledSpecular:
    """The documented mapping from a Principled BSDF's inputs to ``ks``, ``n`` and ``Os``.

    - ``α = roughness²`` (Blender's), and Blinn-Phong's exponent for Beckmann's ``α``:
      ``n_H = 2/α² − 2`` (Walter et al. 2007), for the BLINN model's ``(N·H)^n``. PHONG's
      ``(R·V)^n`` measures twice the angle near the highlight, ``cos^n(2θ) ≈ cos^(4n)(θ)``,
      so there ``n = n_H/4``. Each clamped to [1, 10000] on its own (``ks`` below takes
      the clamped ``n_H``: the lobe it normalises).
    - Reflectance at normal incidence: dielectric ``F0 = ((IOR − 1)/(IOR + 1))² · 2·level``
      (Specular IOR Level 0.5 leaves the IOR's, 0 removes it, 1 doubles it), tinted by
      Specular Tint; a metal's is its Base Color: ``F = (1 − m)·F0·tint + m·base``.
    - ``ks = min(1, max(F)·(n_H + 8)/8)``: the normalised Blinn-Phong lobe is
      ``(n_H + 8)/(8π)·cos^n θ_H``, and the equation's terms are π × radiance (its diffuse
      ``kd·Od·(N·L)`` is π × Lambert's), so the π goes; ``Os = F / max(F)`` (white if F = 0).
    """
    alpha = max(float(roughness), 0.0) ** 2
    unclamped = np.inf if alpha <= 0.0 else 2.0 / (alpha * alpha) - 2.0
    n_h = min(max(unclamped, 1.0), MAX_SHININESS)
    # Each exponent clamped on its own: PHONG's n from n_H before n_H's clamp (a stranger's
    # pass: roughness 0.1 gave n 2500, a quarter of the clamped 10000, for the formula's 4999.5).
    n = min(max(unclamped / 4.0, 1.0), MAX_SHININESS) if specular_model == "PHONG" else n_h
    ior = max(float(ior), 1.0)
    f0 = min(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * max(float(ior_level), 0.0), 1.0)
    m = min(max(float(metallic), 0.0), 1.0)
    reflectance = np.clip((1.0 - m) * f0 * np.asarray(tint[:3], np.float64) + m * np.asarray(base_color[:3], np.float64), 0, 1)
    top = float(reflectance.max())
    specular_color = tuple(float(c) for c in (reflectance / top if top > 0.0 else np.ones(3)))
    return PrincipledSpecular(min(1.0, top * (n_h + 8.0) / 8.0), max(n, 1.0), specular_color)
