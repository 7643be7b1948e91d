"""The fixed directions of ambient occlusion and its cosine weights.

docs/theory.md, "Ambient occlusion": ``A`` is the unoccluded share of the hemisphere about
``N``, each direction weighted by its cosine to ``N`` (Lambert's law: the share of the
ambient light a point would receive from there)::

    A = Σ_k c_k·(1 − B_k) / Σ_k c_k,   c_k = max(N·d_k, 0)

over a fixed set of ``2·samples`` directions ``d_k`` spread evenly over the whole sphere:
the ``samples`` of the spherical Fibonacci set's upper half and their opposites, so that
exactly ``samples`` lie in any open hemisphere but for those on its rim; ``B_k`` is 1 when the
ray along ``d_k`` meets a triangle within the distance. The same directions serve every
sample (so the same bake twice is the same bake, and a vertex and a texel at one point with
one normal agree), and each pair of opposite directions is one family of parallel rays
that the ray caster traces together (rays.py: ``d`` and ``−d`` project alike), where a
hemisphere turned to each normal would give every ray its own direction.
"""

from __future__ import annotations

import math

import numpy as np

from .mesh import FloatArray

GOLDEN = (1.0 + math.sqrt(5.0)) / 2.0


def directions(samples: int) -> FloatArray:
    """(2·samples, 3) unit directions evenly over the sphere: the upper half of the spherical
    Fibonacci set of ``M = 2·samples`` points, ``z_i = 1 − (2i + 1)/M``, ``φ_i = 2π·i/golden
    ratio`` for ``i < samples``, then their opposites (row ``samples + i`` is ``−`` row ``i``)."""
    count = 2 * int(samples)
    i = np.arange(int(samples), dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / count
    ring = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = 2.0 * math.pi * i / GOLDEN
    upper = np.stack([ring * np.cos(phi), ring * np.sin(phi), z], axis=1)
    return np.concatenate([upper, -upper])


def weights(normals: FloatArray, toward: FloatArray) -> FloatArray:
    """(M, N) ``c_k = max(N·d_k, 0)`` of (N, 3) unit ``normals`` and (M, 3) directions."""
    return np.maximum(np.asarray(toward, np.float64) @ np.asarray(normals, np.float64).T, 0.0)


def unoccluded_share(cosines: FloatArray, blocked: np.ndarray) -> FloatArray:
    """(N,) ``A = Σ c_k·(1 − B_k) / Σ c_k`` from (M, N) cosines and blocked flags; 1 where no
    direction is above the surface (a zero normal)."""
    total = cosines.sum(axis=0)
    open_ = np.where(blocked, 0.0, cosines).sum(axis=0)
    return np.divide(open_, total, out=np.ones_like(total), where=total > 0.0)
