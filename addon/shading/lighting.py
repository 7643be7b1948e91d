"""The lights, the viewer, and the factors of each light's contribution.

docs/theory.md, "The illumination equation": each light's share is multiplied by
``F_l = f_att(d)·S·V_l``::

    f_att(d) = min(1, 1/(c0 + c1·d + c2·d²))   point, spot and area lights; 1 for a sun
    S        = Blender's spot cone, softened by spot_blend; 1 but for spots
    V_l      = the light's visibility (shadows, FvDFH eq. 16.24): given per sample; 1 without

Each factor is one entry of :data:`LIGHT_FACTORS`, carrying everything its consumers need:
its value at points (the exact equation), whether fast Phong holds it at a triangle's
centroid (``held``: a function of where the light is) or it is given per sample (the same
then in fast and exact Phong, which adds nothing to fast Phong's error), and for a held
factor its interval over a triangle (fast Phong's error bound). No consumer names one.

All vectors are world space, unit, channel-major (3, N) inside (see vectors.py); a constant
vector (a sun's ``L``) stays (3,).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .held import Held, Triangles, dot
from .held import along as along_offsets
from .materials import Materials
from .mesh import FloatArray
from .vectors import cm_dot, cm_matvec, cm_unit, normalize

LightKind = Literal["POINT", "SUN", "SPOT", "AREA"]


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
class SampleFactors:
    """Factors given per sample, from outside the equation (a ray cast): each light's
    visibility ``V_l`` (``visibility``, (L, N): shadows), the ambient occlusion ``A`` that
    multiplies the ambient term (``ambient``, (N,)) and ``A`` as a term of its own
    (``occlusion``, (N,): the Occlusion term, baked whether or not it multiplies the
    ambient term). None: 1."""

    visibility: FloatArray | None = None
    ambient: FloatArray | None = None
    occlusion: FloatArray | None = None

    def __getitem__(self, part) -> SampleFactors:
        return SampleFactors(
            None if self.visibility is None else self.visibility[:, part],
            None if self.ambient is None else self.ambient[part],
            None if self.occlusion is None else self.occlusion[part],
        )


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


def light_vectors(points: FloatArray, light: Light) -> tuple[FloatArray, FloatArray | None]:
    """``L`` toward the light and the distance ``d``; for a sun, one (3,) vector and no ``d``."""
    if light.kind == "SUN":
        return cm_unit(np.asarray(light.axis, np.float64))[0], None
    return cm_unit(np.asarray(light.position, np.float64)[:, None] - points)


# --- the per-light factors ---------------------------------------------------------------

Interval = tuple[FloatArray | float, FloatArray | float, FloatArray | float]  # low, at the centroid, high


@dataclass(frozen=True, eq=False)
class At:
    """Where a factor is evaluated: light ``index`` of the lighting, ``to_light`` (3, N) or (3,)
    and ``distance`` (None for a sun) at the points, and the samples' given factors."""

    light: Light
    index: int
    lighting: Lighting
    to_light: FloatArray | None = None
    distance: FloatArray | None = None
    given: SampleFactors | None = None


@dataclass(frozen=True)
class LightFactor:
    """One factor of a light's contribution.

    ``value(at)``: its value at the points (None: 1 there). ``held``: fast Phong holds it at
    each triangle's centroid; then ``interval(light, lighting, held, triangles)`` gives its
    (lowest, centroid's, highest) value over each triangle (the factors are non-negative,
    so the product's interval is the product of theirs). A factor that is not held is given
    per sample and multiplies fast and exact Phong alike.
    """

    id: str
    description: str
    applies: Callable[[Light], bool]
    value: Callable[[At], FloatArray | None]
    held: bool
    interval: Callable[[Light, Lighting, Held, Triangles], Interval] | None = None


def _attenuation_interval(light: Light, lighting: Lighting, held: Held, triangles: Triangles) -> Interval:
    """``f_att`` is non-increasing in the distance, which lies in ``d − u·r + [0, R²/(2(d − R))]``
    on the triangle (``|x|`` is convex, its Hessian ≤ 1/|x|)."""
    d, radius = held.distance, triangles.radius
    step = [-a for a in held.along]
    near = d - radius
    curve = np.where(near > 0.0, radius * radius / (2.0 * np.where(near > 0.0, near, 1.0)), np.inf)
    d_low = np.maximum(np.maximum(d + np.min(step, axis=0), d - radius), 0.0)
    d_high = np.minimum(d + np.max(step, axis=0) + curve, d + radius)
    c = lighting.attenuation
    return attenuation(d_high, c), attenuation(d, c), attenuation(d_low, c)


def _cone_interval(light: Light, lighting: Lighting, held: Held, triangles: Triangles) -> Interval:
    """``S`` is non-decreasing in the cosine to the spot's axis, bounded on the triangle."""
    if light.spot_frame is not None:
        # A stretched cone: c = normalize(M⁻¹·L)_z. normalize(A·y) moves by at most
        # κ/|y| times y (κ = A's condition number), and |y| ≥ √(1 − δ²/4) on the chord
        # between two unit vectors δ apart.
        cosine = spot_cosine(held.u, light)
        kappa = np.linalg.cond(np.asarray(light.spot_frame, np.float64))
        reach = np.where(held.moved < 2.0, kappa * held.moved / np.sqrt(np.maximum(1.0 - held.moved**2 / 4.0, 1e-300)),
                         np.inf)
        c_low, c_high = cosine - reach, cosine + reach
    else:
        axis = cm_unit(np.asarray(light.axis, np.float64))[0]
        cosine = dot(axis, held.u)  # the cosine to the spot axis of the direction from the light
        # It moves by axis·(J·r + ρ): the linear part exactly (at the corners), at most ``moved``.
        moves = held.linear(along_offsets(axis, triangles.offsets), cosine)
        c_low = np.maximum(cosine + np.min(moves, axis=0) - held.rho, cosine - held.moved)
        c_high = np.minimum(cosine + np.max(moves, axis=0) + held.rho, cosine + held.moved)
    return cone_of_cosine(c_low, light), cone_of_cosine(cosine, light), cone_of_cosine(c_high, light)


def _visibility(at: At) -> FloatArray | None:
    given = at.given
    return None if given is None or given.visibility is None else given.visibility[at.index]


LIGHT_FACTORS: tuple[LightFactor, ...] = (
    LightFactor("ATTENUATION", "f_att(d) = min(1, 1/(c0 + c1·d + c2·d²))", lambda light: light.kind != "SUN",
                lambda at: attenuation(at.distance, at.lighting.attenuation), True, _attenuation_interval),
    LightFactor("SPOT", "S, Blender's spot cone softened by spot_blend", lambda light: light.kind == "SPOT",
                lambda at: spot_cone(at.to_light, at.light), True, _cone_interval),
    LightFactor("VISIBILITY", "V_l, the light's visibility (shadows), given per sample", lambda light: True,
                _visibility, False),
)


def light_factor(at: At, held: bool | None = None) -> FloatArray | None:
    """``F_l`` at the points: the product of the factors that apply (None: 1 everywhere).
    ``held``: True, of the factors fast Phong holds at the centroid only; False, of those
    given per sample only; None, of all."""
    factor = None
    for entry in LIGHT_FACTORS:
        if (held is not None and entry.held != held) or not entry.applies(at.light):
            continue
        value = entry.value(at)
        if value is not None:
            factor = value if factor is None else factor * value
    return factor


def factor_interval(light: Light, lighting: Lighting, held: Held, triangles: Triangles) -> tuple:
    """How far the held factors' product may move on each triangle from its value at the
    centroid (where fast Phong holds it), and its largest value there: ``(change, high)``."""
    low = mid = high = None
    for entry in LIGHT_FACTORS:
        if not entry.held or not entry.applies(light):
            continue
        lo, at, hi = entry.interval(light, lighting, held, triangles)
        low, mid, high = (lo, at, hi) if low is None else (low * lo, mid * at, high * hi)
    if low is None:
        return 0.0, 1.0
    return np.maximum(high - mid, mid - low), high
