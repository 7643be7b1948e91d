"""Shadows' ``V_l`` and ambient occlusion's ``A`` at the points a model lights, by ray casting.

docs/theory.md, "Shadows and ambient occlusion"::

    I = ka·Od·Ia·A + Σ_lights V_l·f_att·S·Il·( kd·Od·max(N·L, 0) + ks·Os·spec )

:class:`CastFactors` is a ``models.GivenFactors``: the surface asks it, with the positions
and unit normals where a model evaluates the equation, for their
:class:`~.lighting.SampleFactors`. ``V_l`` is 0 where the segment toward light ``l`` meets an
occluder (rays.py), else 1; a ray is cast only where it can matter, where ``N·L > 0``
(and inside a spot's cone): elsewhere both per-light terms are 0 whatever ``V_l`` is, and
``V_l`` is left 1. ``A`` is hemisphere.py's share of the fixed directions. Pure numpy:
called from any thread (the image target's workers), it writes nothing it shares.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from . import hemisphere, parallel, rays
from .lighting import Lighting, SampleFactors, light_vectors, spot_cone
from .mesh import FloatArray
from .vectors import column_bounds

# Ambient occlusion's families of rays over all the occluders are kept for the bake while
# they fit in this (each ~128 bytes a triangle); the others are built for each call.
KEPT_BYTES = 256 << 20
FAMILY_BYTES = 128  # a rays.Parallel's boxes, affine coordinates, depths and planes, per triangle


@dataclass(frozen=True, eq=False)
class Occlusion:
    """Ambient occlusion's rays: ``samples`` (about as many in each hemisphere) within
    ``distance`` among ``occluders``; ``ambient``: ``A`` multiplies the ambient term;
    ``term``: the bake's outputs hold ``A`` itself (the Occlusion term)."""

    occluders: rays.Occluders
    samples: int
    distance: float
    ambient: bool = True
    term: bool = False
    _kept: dict = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def share(self, positions: FloatArray, normals: FloatArray, epsilon: float) -> FloatArray:
        """(N,) ``A`` at the points: each direction's family of rays from the points that
        face it, among the triangles within ``distance`` of the points (a box test)."""
        toward = hemisphere.directions(self.samples)
        cosines = hemisphere.weights(normals, toward)
        blocked = np.zeros(cosines.shape, bool)
        near = self.nearby(positions)
        axes = self.samples  # direction k and its opposite, k + samples, are one family
        facing = [np.flatnonzero((cosines[k] > 0.0) | (cosines[k + axes] > 0.0)) for k in range(axes)]
        used = [k for k in range(axes) if len(facing[k])] if len(near) else []

        def cast(k: int) -> np.ndarray:  # one pair of opposite directions, on a thread of its own
            parallel.checkpoint()  # hundreds of directions can take minutes: a stopped bake stops here
            backward = cosines[k + axes, facing[k]] > 0.0
            return self.family(k, toward[k], near).blocked(positions[facing[k]], epsilon, backward)

        for k, result in zip(used, parallel.ordered(cast, used), strict=True):
            backward = cosines[k + axes, facing[k]] > 0.0
            blocked[k, facing[k][~backward]] = result[~backward]
            blocked[k + axes, facing[k][backward]] = result[backward]
        return hemisphere.unoccluded_share(cosines, blocked)

    def family(self, k: int, direction: FloatArray, near: rays.Occluders) -> rays.Parallel:
        """The family of direction ``k`` and its opposite among ``near``: kept for the bake when ``near`` is all the
        occluders and they fit in :data:`KEPT_BYTES` (the image target's chunks and the
        preview's passes then share it)."""
        if near is not self.occluders or FAMILY_BYTES * len(near) * self.samples > KEPT_BYTES:
            return rays.Parallel(near, direction, self.distance)
        with self._lock:  # the image target's workers: one builds it, the others wait for it
            if k not in self._kept:
                self._kept[k] = rays.Parallel(near, direction, self.distance)
            return self._kept[k]

    def nearby(self, positions: FloatArray) -> rays.Occluders:
        """The occluders whose bounding boxes come within ``distance`` of the points' box."""
        occ = self.occluders
        if not len(positions) or not len(occ):
            return occ.select(np.zeros(0, np.int64))
        low, high = column_bounds(positions)
        low, high = low - self.distance, high + self.distance
        least, greatest = occ.bounds
        keep = np.ones(len(occ), bool)
        for axis in range(3):
            keep &= (greatest[axis] >= low[axis]) & (least[axis] <= high[axis])
        return occ if keep.all() else occ.select(keep)


@dataclass(frozen=True, eq=False)
class CastFactors:
    """``V_l`` and ``A`` by ray casting: ``lighting`` the object's lights, ``shadows`` one
    ray family per light (rays.Parallel or rays.Converging, built once for the bake), or
    None for a light that casts no shadow; ``occlusion`` ambient occlusion's rays, or None;
    ``occluders`` what sets the offset ε (rays.offset)."""

    lighting: Lighting
    shadows: tuple[object | None, ...]
    occlusion: Occlusion | None
    occluders: rays.Occluders

    def __post_init__(self) -> None:
        if len(self.shadows) != len(self.lighting.lights):
            raise ValueError("one shadow family (or None) per light")

    def __call__(self, positions: FloatArray, normals: FloatArray) -> SampleFactors:
        positions = np.asarray(positions, np.float64).reshape(-1, 3)
        normals = np.asarray(normals, np.float64).reshape(-1, 3)
        epsilon = rays.offset(self.occluders, positions)
        visibility = None
        if any(family is not None for family in self.shadows):
            visibility = np.ones((len(self.lighting.lights), len(positions)))
            points = np.ascontiguousarray(positions.T)
            for index, (light, family) in enumerate(zip(self.lighting.lights, self.shadows, strict=True)):
                if family is None:
                    continue
                to_light, _ = light_vectors(points, light)
                facing = (normals @ to_light if to_light.ndim == 1 else np.einsum("ij,ji->i", normals, to_light)) > 0.0
                if light.kind == "SPOT":
                    facing &= spot_cone(to_light, light) > 0.0
                rows = np.flatnonzero(facing)
                if len(rows):
                    visibility[index, rows[family.blocked(positions[rows], epsilon)]] = 0.0
        ambient = occlusion = None
        if self.occlusion is not None:
            share = self.occlusion.share(positions, normals, epsilon)
            ambient = share if self.occlusion.ambient else None
            occlusion = share if self.occlusion.term else None
        return SampleFactors(visibility, ambient, occlusion)


def family(light, occluders: rays.Occluders):
    """The ray family of ``light``'s shadow rays: parallel for a sun (toward ``L``), else
    converging on the light's position (an area light's centre, as it is lit)."""
    if light.kind == "SUN":
        return rays.Parallel(occluders, np.asarray(light.axis, np.float64))
    return rays.Converging(occluders, np.asarray(light.position, np.float64))
