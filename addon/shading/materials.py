"""Materials: the coefficients of the illumination equation, as a table and per sample.

docs/theory.md, "The illumination equation": ``ka, kd, ks`` in [0, 1], shininess ``n`` ≥ 1,
diffuse colour ``Od``, specular colour ``Os`` and the specular model. Faces name a row of
a :class:`Materials` table; :class:`SampleMaterials` is what the equation takes: the
table and each sample's row (and, where a texture gives ``Od``, each sample's own).
"""

from __future__ import annotations

from dataclasses import dataclass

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

    def at(self, rows: IntArray, diffuse: FloatArray | None = None) -> SampleMaterials:
        """Each sample's material: row ``rows[k]`` of this table (and, if given, its own ``Od``)."""
        return SampleMaterials(self, np.asarray(rows, np.int64).ravel(), diffuse)

    def shiny(self, rows: IntArray | None = None) -> bool:
        """True when a material in use (all, or those of ``rows``) has a specular term."""
        ks = self.ks
        if rows is not None:
            ks = ks[np.bincount(np.asarray(rows, np.int64).ravel(), minlength=len(ks)) > 0]
        return bool(np.any(ks > 0.0))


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
