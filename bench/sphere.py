"""The bench's meshes as numpy arrays (no bpy): the UV sphere and the displaced grids.
``scene.py`` makes Blender meshes of them; ``uv_raster.py`` rasterises the sphere's UV
triangles and ``shading_ab.py`` shades both without Blender."""

from __future__ import annotations

import numpy as np


def sphere_arrays(segments: int, rings: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions (V·3 float32), corner vertices and face starts (int32), corner UVs (C·2 float32)
    of a unit latitude/longitude sphere with the counts of ``primitive_uv_sphere_add``.

    Quads between the inner rings and a fan of triangles at each pole; u = longitude / 2π,
    v = 1 − colatitude / π, pole corners at mid-segment. UVs are per corner, so the seam
    (u = 0 | 1) needs no split vertices: the last column's faces simply use u = 1.
    """
    s, r = segments, rings
    theta = np.pi * np.arange(1, r) / r  # colatitude of the inner rings
    phi = 2.0 * np.pi * np.arange(s) / s
    ring = np.stack(
        [np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)), np.outer(np.cos(theta), np.ones(s))],
        axis=-1,
    )
    positions = np.concatenate([[(0.0, 0.0, 1.0)], ring.reshape(-1, 3), [(0.0, 0.0, -1.0)]]).astype(np.float32)
    north, south = 0, len(positions) - 1

    def vertex(k, j):  # inner ring k (1 … r−1), segment j (wrapping round)
        return 1 + (k - 1) * s + j % s

    def uv(k, j):  # ring k (0 … r), column j (0 … s: the seam's two sides are 0 and s)
        return np.stack(np.broadcast_arrays(j / s, 1.0 - k / r), axis=-1)

    j = np.arange(s)
    k, q = (a.ravel() for a in np.meshgrid(np.arange(1, r - 1), j, indexing="ij"))
    # Each face down its meridian, then east: counter-clockwise from outside and in UV space.
    faces = [
        ([np.full(s, north), vertex(1, j), vertex(1, j + 1)], [uv(0, j + 0.5), uv(1, j), uv(1, j + 1)]),
        (
            [vertex(k, q), vertex(k + 1, q), vertex(k + 1, q + 1), vertex(k, q + 1)],
            [uv(k, q), uv(k + 1, q), uv(k + 1, q + 1), uv(k, q + 1)],
        ),
        ([vertex(r - 1, j), np.full(s, south), vertex(r - 1, j + 1)], [uv(r - 1, j), uv(r, j + 0.5), uv(r - 1, j + 1)]),
    ]
    corners = np.concatenate([np.stack(v, axis=-1).ravel() for v, _ in faces]).astype(np.int32)
    uvs = np.concatenate([np.stack(t, axis=1).ravel() for _, t in faces]).astype(np.float32)
    sizes = np.concatenate([np.full(len(v[0]), len(v)) for v, _ in faces])
    return positions.ravel(), corners, (np.cumsum(sizes) - sizes).astype(np.int32), uvs


def sphere_uv_triangles(segments: int, rings: int) -> np.ndarray:
    """(T, 3, 2) float64 UVs of the sphere's loop triangles, in Blender's order: each face's
    triangles in face order, a quad (0, 1, 2) then (0, 2, 3) (Blender's quad tessellation;
    the image target reads ``loop_triangles`` of this mesh the same way). The UVs pass
    through float32, as the mesh's FLOAT2 attribute holds them."""
    _, _, face_starts, uvs = sphere_arrays(segments, rings)
    uvs = uvs.reshape(-1, 2).astype(np.float64)
    quad = np.diff(np.append(face_starts, len(uvs))) == 4
    first = np.stack([face_starts, face_starts + 1, face_starts + 2], axis=1)
    second = np.stack([face_starts, face_starts + 2, face_starts + 3], axis=1)[quad]
    # Each face's triangles together, in face order: a quad's second right after its first.
    key = np.concatenate([2 * np.arange(len(face_starts)), 2 * np.flatnonzero(quad) + 1])
    return uvs[np.concatenate([first, second])[np.argsort(key)]]


def grid_arrays(side: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions (V·3 float32) and quad corners (4F int32) of a displaced side×side grid."""
    axis = np.linspace(-1.0, 1.0, side, dtype=np.float32)
    x, y = np.meshgrid(axis, axis, indexing="xy")
    z = 0.1 * np.sin(5.0 * x) * np.cos(5.0 * y)
    positions = np.stack([x, y, z], axis=-1).astype(np.float32).ravel()
    i = np.arange(side - 1)
    first = (i[None, :] + side * i[:, None]).ravel()  # lower-left vertex of every quad
    corners = np.stack([first, first + 1, first + 1 + side, first + side], axis=-1)
    return positions, corners.astype(np.int32).ravel()
