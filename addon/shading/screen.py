"""Triangles → pixel samples through a camera (docs/theory.md, "Where each model is evaluated": the preview).

The screen-space sample source beside the UV one: vertices are projected, the same
rasteriser (``raster.UVRaster``) covers pixel centres exactly with its top-left rule,
barycentric weights are made perspective-correct, and a depth test keeps the nearest
surface at each pixel. The samples are then shaded by the same ``SurfaceShader`` as
texels, so a preview tile and an image bake of one model are one computation.

Camera space looks down −Z with +Y up (Blender's convention). Triangles with a corner
behind the near plane are skipped rather than clipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import FloatArray, IntArray
from .raster import UVRaster


@dataclass(frozen=True)
class Camera:
    """What projecting needs of a camera.

    ``world_to_camera`` is the inverse of the camera's world matrix. Perspective: ``scale``
    is the focal length over the sensor size along the fitted axis (``lens/sensor``);
    orthographic: ``scale`` is 1 / ``ortho_scale``. Either way a point at camera-space
    (x, y) maps to ``(x·s, y·s·aspect_fix)`` in units of the fitted image side.
    """

    world_to_camera: FloatArray  # (4, 4)
    perspective: bool
    scale: float
    width: int
    height: int
    near: float = 1e-3
    shift: tuple[float, float] = (0.0, 0.0)

    def project(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(N, 3) world points → (N, 2) image coordinates in 0–1 and (N,) depth (> 0 in front)."""
        m = np.asarray(self.world_to_camera, np.float64)
        camera = points @ m[:3, :3].T + m[:3, 3]
        depth = -camera[:, 2]
        # Blender fits the sensor to the larger image side.
        side = max(self.width, self.height)
        fit = np.array([side / self.width, side / self.height])
        if self.perspective:
            safe = np.where(depth > 0.0, depth, 1.0)
            xy = camera[:, :2] / safe[:, None] * self.scale
        else:
            xy = camera[:, :2] * self.scale
        return xy * fit + 0.5 + np.asarray(self.shift) * fit, depth


@dataclass(frozen=True, eq=False)
class PixelSamples:
    """The visible surface at each covered pixel: flat pixel index, triangle, weights."""

    pixel: IntArray
    triangle: IntArray
    bary: FloatArray  # perspective-correct: weights of the corners' world positions
    depth: FloatArray


def rasterize(camera: Camera, corners: FloatArray) -> PixelSamples:
    """All pixel samples of (T, 3, 3) world-space triangles, before the depth test."""
    corners = np.asarray(corners, np.float64).reshape(-1, 3, 3)
    screen, depth = camera.project(corners.reshape(-1, 3))
    screen, depth = screen.reshape(-1, 3, 2), depth.reshape(-1, 3)
    in_front = np.flatnonzero(np.all(depth > camera.near, axis=1))
    raster = UVRaster(screen[in_front], camera.width, camera.height)
    pixels, triangles, weights = [], [], []
    for chunk in raster.chunks():
        pixels.append(chunk.texel)
        triangles.append(in_front[chunk.triangle])
        weights.append(np.array(chunk.bary))
    if not pixels:
        return PixelSamples(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
    triangle = np.concatenate(triangles)
    screen_bary = np.concatenate(weights)
    corner_depth = depth[triangle]
    if camera.perspective:
        # Screen-space weights interpolate 1/depth linearly: b_k/z_k, renormalised.
        over_z = screen_bary / corner_depth
        inverse_depth = over_z.sum(axis=1)
        bary = over_z / inverse_depth[:, None]
        sample_depth = 1.0 / inverse_depth
    else:
        bary = screen_bary
        sample_depth = (screen_bary * corner_depth).sum(axis=1)
    return PixelSamples(np.concatenate(pixels), triangle, bary, sample_depth)


def nearest(samples: list[PixelSamples]) -> tuple[list[np.ndarray], np.ndarray]:
    """The depth test over several objects' samples.

    Returns, per object, the indices of its samples that are the nearest at their pixel,
    and the flat indices of all covered pixels.
    """
    owner = np.concatenate([np.full(len(s.pixel), k) for k, s in enumerate(samples)]) if samples else np.zeros(0, int)
    pixel = np.concatenate([s.pixel for s in samples]) if samples else np.zeros(0, np.int64)
    depth = np.concatenate([s.depth for s in samples]) if samples else np.zeros(0)
    local = np.concatenate([np.arange(len(s.pixel)) for s in samples]) if samples else np.zeros(0, int)
    order = np.lexsort((depth, pixel))
    first = np.ones(len(order), bool)
    first[1:] = pixel[order[1:]] != pixel[order[:-1]]
    winners = order[first]
    return [local[winners[owner[winners] == k]] for k in range(len(samples))], pixel[winners]
