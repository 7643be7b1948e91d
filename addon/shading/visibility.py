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

from dataclasses import dataclass

import numpy as np

from . import hemisphere, rays
from .lighting import Lighting, SampleFactors, light_vectors, spot_cone
from .mesh import FloatArray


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

    def share(self, positions: FloatArray, normals: FloatArray, epsilon: float) -> FloatArray:
        """(N,) ``A`` at the points: each direction's family of rays from the points that
        face it, among the triangles within ``distance`` of the points (a box test)."""
        toward = hemisphere.directions(self.samples)
        cosines = hemisphere.weights(normals, toward)
        blocked = np.zeros(cosines.shape, bool)
        near = self.nearby(positions)
        if len(near):
            for k, direction in enumerate(toward):
                facing = np.flatnonzero(cosines[k] > 0.0)
                if len(facing):
                    family = rays.Parallel(near, direction, self.distance)
                    blocked[k, facing] = family.blocked(positions[facing], epsilon)
        return hemisphere.unoccluded_share(cosines, blocked)

    def nearby(self, positions: FloatArray) -> rays.Occluders:
        """The occluders whose bounding boxes come within ``distance`` of the points' box."""
        occ = self.occluders
        if not len(positions) or not len(occ):
            return occ.select(np.zeros(0, np.int64))
        low = positions.min(axis=0) - self.distance
        high = positions.max(axis=0) + self.distance
        corners = [occ.corner(k) for k in range(3)]
        keep = np.ones(len(occ), bool)
        for axis in range(3):
            keep &= rays.highest(np.stack([c[axis] for c in corners])) >= low[axis]
            keep &= rays.lowest(np.stack([c[axis] for c in corners])) <= high[axis]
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
