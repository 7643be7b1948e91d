"""The illumination model evaluated exactly at samples: ambient, diffuse and specular over a set of lights.

docs/theory.md, "The illumination equation" (Foley, van Dam, Feiner, Hughes, eq. 16.15, coloured)::

    I = ka·Od·Ia·A + Σ_lights F_l·Il·( kd·Od·max(N·L, 0) + ks·Os·spec ),   F_l = f_att(d)·S·V_l
    spec = the sample's specular model's lobe of its cosine (specular.py); spec = 0 where N·L <= 0

All vectors are world space, unit, and point away from the surface. The samples
(positions and normals, and the factors given per sample), their materials and the
lighting (``lighting.py``: the lights, the viewer and the per-light factors) are the
equation's inputs; its terms and their sum are ``equation.py``'s, the specular models
``specular.py``'s. The scene's lights are named from here too (``Light``, ``Lighting``,
``Viewer``): they are the equation's inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import equation
from .equation import FULL, Accumulator, Coefficients, Outputs, TermInputs, needs_viewer
from .lighting import (  # noqa: F401  (the equation's inputs, named from here by its callers)
    At,
    Light,
    LightFactor,
    Lighting,
    SampleFactors,
    Viewer,
    attenuation,
    light_factor,
    light_vectors,
    spot_factor,
)
from .materials import SampleMaterials
from .mesh import FloatArray
from .parallel import map_chunks
from .vectors import cm_add, cm_dot, cm_unit

# Samples are lit in chunks so that the float64 temporaries stay a few tens of MB.
CHUNK = 1 << 17


@dataclass(frozen=True, eq=False)
class SurfaceSamples:
    """Points to light: world positions and unit normals, one row each, and the factors
    given per sample (shadows' ``V_l``, ambient occlusion's ``A``), if any."""

    positions: FloatArray
    normals: FloatArray
    factors: SampleFactors | None = None

    def __len__(self) -> int:
        return len(self.positions)


class ExactDots:
    """The dot products of exact unit vectors, for a specular model (see ``specular.Dots``).

    ``shared`` keeps what does not depend on the light (``N·V``) across the lights of a chunk.
    """

    def __init__(self, n: FloatArray, l: FloatArray, v: FloatArray, n_l: FloatArray, shared: dict):
        self.n, self.l, self.v, self.n_l, self._shared = n, l, v, n_l, shared

    def n_v(self) -> FloatArray:
        if "n_v" not in self._shared:
            self._shared["n_v"] = cm_dot(self.n, self.v)
        return self._shared["n_v"]

    def l_v(self) -> FloatArray:
        return cm_dot(self.l, self.v)

    def n_h(self) -> FloatArray:
        return cm_dot(self.n, cm_unit(cm_add(self.l, self.v))[0])


def illuminate(samples: SurfaceSamples, materials: SampleMaterials, lighting: Lighting,
               outputs: Outputs = FULL) -> np.ndarray:
    """Evaluate the illumination equation at each sample; returns (N, 3·groups) float32 linear
    RGB, one colour per group of ``outputs`` (the full illumination by default: (N, 3)).

    ``samples.normals`` must be unit (or zero: a zero normal receives ambient light only);
    ``materials`` gives each sample's coefficients (and, where a texture gives it, its own ``Od``).
    Positions and normals given as (N, 3) views of channel-major (3, N) arrays (``p.T``, as
    the shaders interpolate them) are read in place; others are made channel-major a chunk
    at a time.
    """
    points = _channels(samples.positions)
    normals = _channels(samples.normals)
    if not (points.shape[1] == normals.shape[1] == len(materials)):
        raise ValueError("points, normals and materials must have one row per sample")
    if lighting.viewer is None and needs_viewer(outputs, materials.table, materials.rows, lighting):
        raise ValueError("a material has a specular term (ks > 0) but there is no viewer")
    out = np.empty((points.shape[1], outputs.width), np.float32)
    given = samples.factors

    def chunk(part: slice) -> None:  # each chunk writes its own rows: the same result on any number of threads
        colors = _illuminate_chunk(points[:, part], normals[:, part], materials[part], lighting, outputs,
                                   None if given is None else given[part])
        for channel, row in enumerate(colors):  # one strided row at a time: 8x faster than out[part] = colors.T
            out[part, channel] = row

    map_chunks(chunk, points.shape[1], CHUNK)
    return out


def _channels(rows: FloatArray) -> FloatArray:
    """(3, N) float64 of (N, 3) rows: their own memory when they are a transposed channel-major
    array (each of the three rows then contiguous), else a channel-major copy."""
    rows = np.asarray(rows, np.float64).reshape(-1, 3)
    channels = rows.T
    if channels.strides[1] == channels.itemsize:  # each channel a contiguous run
        return channels
    return np.ascontiguousarray(channels)


def _illuminate_chunk(p: FloatArray, n: FloatArray, materials: SampleMaterials, lighting: Lighting,
                      outputs: Outputs, given: SampleFactors | None) -> FloatArray:
    """:func:`illuminate` on one chunk of channel-major (3, N) points and normals.

    Each term of ``outputs`` (``equation.TERMS``) gives its weight; a term summed over the
    lights gives, per light, ``x`` as one number per sample (``F_l`` folded in), one row of
    a (terms × lights, N) table, which the accumulator then spreads over the three channels
    with one small matrix product per group (``Accumulator.lights``).
    """
    mats, rows = materials.table, materials.rows
    if rows.min() == rows.max():
        rows = rows[:1]  # one material: its row broadcasts, no per-sample gather
    od = mats.diffuse[rows].T if materials.diffuse is None else materials.diffuse.T  # (3, 1) or (3, N)
    coefficients = Coefficients(mats.ka[rows], mats.kd[rows], mats.ks[rows], od, mats.specular[rows].T)
    terms = [t for t in equation.TERMS if t.id in outputs]
    weights = {t.id: t.weight(coefficients) for t in terms}
    total = Accumulator(outputs, p.shape[1], weights)
    # The terms summed over the lights: those with a weight anywhere (none adds 0·x), and a viewer when they read V.
    lit = [t for t in terms if t.per_light and lighting.lights and np.any(weights[t.id])]
    if lit:
        inputs = TermInputs(mats.shininess[rows], mats.specular_model[rows], np.unique(mats.specular_model[rows]))
        v = lighting.viewer.vectors(p) if any(t.needs_viewer for t in lit) else None
        lights = len(lighting.lights)
        table = np.empty((len(lit) * lights, p.shape[1]))
        shared: dict = {}
        for j, light in enumerate(lighting.lights):
            l, distance = light_vectors(p, light)
            dots = ExactDots(n, l, v, cm_dot(n, l), shared)
            factor = light_factor(At(light, j, lighting, l, distance, given))
            for k, t in enumerate(lit):
                row = table[k * lights + j]
                x = t.value(dots, inputs, row)
                if x is not row:
                    row[...] = x
                if factor is not None:
                    row *= factor
        colors = np.stack([np.asarray(light.color, np.float64) for light in lighting.lights], axis=1)
        total.lights(table, {t.id: slice(k * lights, (k + 1) * lights) for k, t in enumerate(lit)}, colors)
    for t in terms:
        if not t.per_light:
            total.unlit(t.id, t.light(lighting), None if given is None else t.given(given))
    return total.result()
