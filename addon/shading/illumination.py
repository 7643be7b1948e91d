"""The illumination model: ambient, diffuse and specular over a set of lights.

docs/theory.md, "The illumination equation" (Foley, van Dam, Feiner, Hughes, eq. 16.15, coloured)::

    I = ka·Od·Ia + Σ_lights f_att(d)·S·Il·( kd·Od·max(N·L, 0) + ks·Os·spec )
    spec = max(R·V, 0)^n  (PHONG)   or   max(N·H, 0)^n  (BLINN);   spec = 0 where N·L <= 0
    f_att(d) = min(1, 1/(c0 + c1·d + c2·d²))  for point, spot and area lights; 1 for sun

All vectors are world space, unit, and point away from the surface. The samples
(positions and normals), their materials and the lighting are the equation's three
inputs; the specular models are in ``specular.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .materials import Materials, SampleMaterials
from .mesh import FloatArray
from .parallel import map_chunks
from .specular import specular_cosine
from .vectors import cm_add, cm_dot, cm_matvec, cm_unit, normalize

LightKind = Literal["POINT", "SUN", "SPOT", "AREA"]

# Samples are lit in chunks so that the float64 temporaries stay a few tens of MB.
CHUNK = 1 << 17


@dataclass(frozen=True, eq=False)
class Light:
    """A light in world space.

    ``axis`` is the light object's world +Z axis: a sun shines along −axis (so ``L = axis``),
    a spot points along −axis. ``color`` is ``Il``: the light's colour × its textbook
    intensity. ``spot_size`` is Blender's full cone angle (radians), ``spot_blend`` its
    softness in [0, 1].
    """

    kind: LightKind
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    spot_size: float = math.pi
    spot_blend: float = 0.0
    # A spot's world 3×3 matrix inverted, row by row, when its object scale is not uniform:
    # the cone is then Blender's stretched one (Cycles measures the angle in the light's
    # unscaled frame). None: a round cone about ``axis``.
    spot_frame: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("POINT", "SUN", "SPOT", "AREA"):
            raise ValueError(f"unknown light kind {self.kind!r}")


@dataclass(frozen=True, eq=False)
class Viewer:
    """The scene camera: a position (perspective) or a direction toward it (orthographic)."""

    position: tuple[float, float, float] | None = None
    direction: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if (self.position is None) == (self.direction is None):
            raise ValueError("a viewer has either a position or a direction")

    def vectors(self, points: FloatArray) -> FloatArray:
        """``V`` toward the viewer from (3, N) points: (3, N), or one (3,) if orthographic."""
        if self.direction is not None:
            return cm_unit(np.asarray(self.direction, np.float64))[0]
        return cm_unit(np.asarray(self.position, np.float64)[:, None] - points)[0]


@dataclass(frozen=True, eq=False)
class Lighting:
    """Everything about the scene that the equation needs besides the surface."""

    lights: tuple[Light, ...] = ()
    ambient: tuple[float, float, float] = (1.0, 1.0, 1.0)  # Ia
    attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0)  # c0, c1, c2
    viewer: Viewer | None = None

    def needs_viewer(self, materials: Materials, rows=None) -> bool:
        """True when a material in use (of ``rows``, or any) has a specular term under a light, so ``V`` matters."""
        return bool(self.lights) and materials.shiny(rows)


@dataclass(frozen=True, eq=False)
class SurfaceSamples:
    """Points to light: world positions and unit normals, one row each."""

    positions: FloatArray
    normals: FloatArray

    def __len__(self) -> int:
        return len(self.positions)


def attenuation(distance: FloatArray, c: tuple[float, float, float]) -> FloatArray:
    """``f_att(d) = min(1, 1/(c0 + c1·d + c2·d²))``; a non-positive denominator gives 1.

    Written as ``1/max(denominator, 1)``: the same for every denominator, and it never
    divides by a tiny or non-positive one (no overflow warning, no NaN).
    """
    c0, c1, c2 = c
    denominator = c0 + distance * (c1 + distance * c2)
    return 1.0 / np.maximum(denominator, 1.0)


def spot_factor(to_light: FloatArray, light: Light) -> FloatArray:
    """``S``: Blender's spot cone, softened by ``spot_blend`` (docs/theory.md).

    With ``c = cos`` of the angle between the spot axis and the direction to the point,
    ``c0 = cos(spot_size/2)`` and ``w = (1 − c0)·spot_blend``: 0 outside the cone
    (``c ≤ c0``), ``smoothstep((c − c0)/w)`` in the blend band, 1 inside.
    ``to_light`` is (N, 3) unit vectors from the points toward the light.
    """
    return spot_cone(np.ascontiguousarray(np.asarray(to_light, np.float64).T), light)


def spot_cone(to_light: FloatArray, light: Light) -> FloatArray:
    """:func:`spot_factor` on channel-major (3, N) vectors."""
    return cone_of_cosine(spot_cosine(to_light, light), light)


def spot_cosine(to_light: FloatArray, light: Light) -> FloatArray:
    """The cosine of the angle to the spot's axis of the direction from the light to each
    point (``to_light``: channel-major unit vectors toward the light): ``axis·L``, or, for a
    non-uniformly scaled spot, the same taken in the light's unscaled frame,
    ``normalize(M⁻¹·L)_z``, as Cycles does."""
    if light.spot_frame is None:
        spot_dir = -normalize(np.asarray(light.axis, np.float64))  # a spot points along −Z
        return -cm_dot(spot_dir, to_light)
    local, _ = cm_unit(cm_matvec(np.asarray(light.spot_frame, np.float64), to_light))
    return local[2]


def cone_of_cosine(c: FloatArray, light: Light) -> FloatArray:
    """``S`` of :func:`spot_factor` as a function of ``c``, the cosine of the angle between
    the spot axis and the direction to the point: non-decreasing in ``c``."""
    c0 = math.cos(min(light.spot_size, math.pi) / 2.0)
    width = (1.0 - c0) * min(max(light.spot_blend, 0.0), 1.0)
    if width <= 1e-12:  # no blend band to speak of (and no overflow dividing by it)
        return (c > c0).astype(np.float64)
    t = np.clip((c - c0) / width, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


# Inside the equation vectors are channel-major, (3, N) (see vectors.py); a constant
# vector (a sun's L, an orthographic V) stays (3,), so its dot products are
# matrix-vector products.


def light_vectors(points: FloatArray, light: Light) -> tuple[FloatArray, FloatArray | None]:
    """``L`` toward the light and the distance ``d``; for a sun, one (3,) vector and no ``d``."""
    if light.kind == "SUN":
        return cm_unit(np.asarray(light.axis, np.float64))[0], None
    return cm_unit(np.asarray(light.position, np.float64)[:, None] - points)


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


def illuminate(samples: SurfaceSamples, materials: SampleMaterials, lighting: Lighting) -> np.ndarray:
    """Evaluate the illumination equation at each sample; returns (N, 3) float32 linear RGB.

    ``samples.normals`` must be unit (or zero: a zero normal receives ambient light only);
    ``materials`` gives each sample's coefficients (and, where a texture gives it, its own ``Od``).
    """
    points = np.asarray(samples.positions, np.float64).reshape(-1, 3)
    normals = np.asarray(samples.normals, np.float64).reshape(-1, 3)
    if not (len(points) == len(normals) == len(materials)):
        raise ValueError("points, normals and materials must have one row per sample")
    if lighting.viewer is None and lighting.needs_viewer(materials.table, materials.rows):
        raise ValueError("a material has a specular term (ks > 0) but there is no viewer")
    out = np.empty((len(points), 3), np.float32)

    def chunk(part: slice) -> None:  # each chunk writes its own rows: the same result on any number of threads
        p = np.ascontiguousarray(points[part].T)
        n = np.ascontiguousarray(normals[part].T)
        out[part] = _illuminate_chunk(p, n, materials[part], lighting).T

    map_chunks(chunk, len(points), CHUNK)
    return out


def _illuminate_chunk(p: FloatArray, n: FloatArray, materials: SampleMaterials, lighting: Lighting) -> FloatArray:
    """:func:`illuminate` on one chunk of channel-major (3, N) points and normals.

    Per light, the diffuse and specular factors are formed as one number per sample
    (attenuation and spot folded in) and only then spread over the three channels.
    """
    mats, rows = materials.table, materials.rows
    if rows.min() == rows.max():
        rows = rows[:1]  # one material: its row broadcasts, no per-sample gather
    od = mats.diffuse[rows].T if materials.diffuse is None else materials.diffuse.T  # (3, 1) or (3, N)
    color = np.empty(p.shape)
    color[:] = mats.ka[rows] * od * np.asarray(lighting.ambient, np.float64)[:, None]
    if not lighting.lights:
        return color
    diffuse_k = mats.kd[rows] * od
    ks = mats.ks[rows]
    specular_on = bool(np.any(ks > 0.0))
    if specular_on:
        specular_k = ks * mats.specular[rows].T
        shininess = mats.shininess[rows]
        column = mats.specular_model[rows]
        in_use = np.unique(column)
        v = lighting.viewer.vectors(p)
        shared: dict = {}
    for light in lighting.lights:
        l, distance = light_vectors(p, light)
        n_dot_l = cm_dot(n, l)
        diffuse = np.maximum(n_dot_l, 0.0)
        spec = None
        if specular_on:
            cosine = specular_cosine(ExactDots(n, l, v, n_dot_l, shared), column, in_use)
            np.clip(cosine, 0.0, 1.0, out=cosine)
            spec = np.power(cosine, shininess)
            spec[n_dot_l <= 0.0] = 0.0
        if distance is not None:
            factor = attenuation(distance, lighting.attenuation)
            if light.kind == "SPOT":
                factor *= spot_cone(l, light)
            diffuse *= factor
            if spec is not None:
                spec *= factor
        il = np.asarray(light.color, np.float64)[:, None]
        color += diffuse * (diffuse_k * il)
        if spec is not None:
            color += spec * (specular_k * il)
    return color
