"""Geometry and compositions of the core the unit tests share (a helper module: test files
import it, never each other), among them what only tests use, which the add-on does not ship."""

from __future__ import annotations

import math

import numpy as np

from addon.shading.mesh import MeshArrays
from addon.shading.taylor import FastPhong, NormalField
from addon.shading.udim import candidate_tiles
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


def mesh_of(positions, faces, face_material=None, corner_normals=None) -> MeshArrays:
    """A :class:`MeshArrays` from a list of faces, each a sequence of vertex indices."""
    sizes = np.array([len(f) for f in faces], np.int64)
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1])) if len(sizes) else np.zeros(0, np.int64)
    corner_verts = np.concatenate([np.asarray(f, np.int64) for f in faces]) if faces else np.zeros(0, np.int64)
    return MeshArrays(positions, corner_verts, starts, face_material, corner_normals)


def face_subset(mesh: MeshArrays, faces) -> MeshArrays:
    """The faces ``faces`` of ``mesh`` as a mesh of their own (same vertices), in that order."""
    faces = np.asarray(faces, np.int64)
    sizes = mesh.face_sizes[faces]
    local = np.cumsum(sizes) - sizes
    corners = np.repeat(mesh.face_starts[faces] - local, sizes) + np.arange(int(sizes.sum()))
    return MeshArrays(mesh.positions, mesh.corner_verts[corners], local, mirrored=mesh.mirrored)


def taylor_coefficients(A, B, C, L) -> np.ndarray:
    """Fast Phong's coefficients ``T0..T5`` of ``L·N/|N|`` about ``x = y = 0``, (6, T), for (T, 3)
    ``A, B, C`` (the normal field ``N(x, y) = A·x + B·y + C``) and ``L`` (3,) or (T, 3): what
    ``taylor.NormalField`` computes for each triangle, in the spec's layout."""
    field_ = NormalField.from_vectors(*(np.asarray(v, np.float64).reshape(-1, 3).T for v in (A, B, C)))
    L = np.asarray(L, np.float64)
    return field_.coefficients(L if L.ndim == 1 else L.reshape(-1, 3).T)


def shade_fast_phong(triangle_normals, triangle_centroids, triangle_material, materials, sample_triangle, sample_bary,
                     lighting) -> np.ndarray:
    """FAST_PHONG of the samples in one call: the per-triangle set-up, then the samples."""
    return FastPhong(triangle_normals, triangle_centroids, triangle_material, materials, lighting)(
        sample_triangle, sample_bary
    )


def reaches_past_first_tile(uv) -> bool:
    """Whether any UV triangle reaches outside the 0–1 square (what an ordinary image bakes)."""
    tiles, outside = candidate_tiles(uv)
    return bool(outside) or bool(np.any(tiles != 1001))


def cmyk_to_rgb(cmyk) -> np.ndarray:
    """The spec's inverse, written out: ``R = (1−C)(1−K)``, likewise G, B."""
    cmyk = np.asarray(cmyk, np.float64)
    return (1.0 - cmyk[..., :3]) * (1.0 - cmyk[..., 3:4])
