"""Random geometry the unit tests share (a helper module: test files import it, never each other)."""

from __future__ import annotations

import math

import numpy as np

from addon.shading.vectors import normalize


def unit(v):
    """Unit rows of any (..., 3) array."""
    return normalize(np.asarray(v, float).reshape(-1, 3)).reshape(np.shape(v))


def cone(axes, spread, count, gen):
    """``count`` random unit vectors per axis, uniform over the cap of apex angle ``spread``
    (half-angle ``spread/2``): any two of them are at most ``spread`` apart. (T, count, 3)."""
    cos_max = math.cos(spread / 2.0)
    z = gen.uniform(cos_max, 1.0, (len(axes), count))
    phi = gen.uniform(0.0, 2.0 * math.pi, (len(axes), count))
    r = np.sqrt(1.0 - z * z)
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = unit(np.cross(axes, helper))
    w = np.cross(axes, u)
    return (
        (r * np.cos(phi))[..., None] * u[:, None]
        + (r * np.sin(phi))[..., None] * w[:, None]
        + z[..., None] * axes[:, None]
    )
