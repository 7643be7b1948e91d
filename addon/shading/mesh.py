"""A polygon mesh as plain arrays, the form every other module of the core works on.

The layout is Blender's own (``Mesh.attributes['.corner_vert']`` and the polygons'
``loop_start``): faces are runs of consecutive corners, each corner names one vertex.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]  # or np.int32: MeshArrays.corner_verts as Blender gives it


@dataclass(frozen=True, eq=False)
class MeshArrays:
    """World-space mesh geometry.

    positions:     (V, 3) vertex positions ``P = M·p``.
    corner_verts:  (L,) vertex index of each face corner: int64, or int32 as Blender's
                   ``.corner_vert`` is read (kept as given: an int64 copy is a fresh
                   8 bytes a corner, page-faulted in each bake; the passes that gather
                   by it widen one chunk at a time).
    face_starts:   (F,) index of each face's first corner (ascending, as in Blender).
    face_material: (F,) row of each face's material in a :class:`Materials` table.
    corner_normals: optional (L, 3) unit normals of the mesh itself (``normal_source='MESH'``).
    mirrored:      the world matrix mirrors (negative determinant), which reverses every
                   face's winding as seen in world space.
    """

    positions: FloatArray
    corner_verts: IntArray
    face_starts: IntArray
    face_material: IntArray = field(default=None)  # type: ignore[assignment]
    corner_normals: FloatArray | None = None
    mirrored: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", np.asarray(self.positions, np.float64).reshape(-1, 3))
        corner_verts = np.asarray(self.corner_verts)
        if corner_verts.dtype != np.int32:  # Blender's own int32 indices stay as they are
            corner_verts = corner_verts.astype(np.int64, copy=False)
        object.__setattr__(self, "corner_verts", corner_verts.ravel())
        object.__setattr__(self, "face_starts", np.asarray(self.face_starts, np.int64).ravel())
        if self.face_material is None:
            object.__setattr__(self, "face_material", np.zeros(self.face_count, np.int64))
        else:
            object.__setattr__(self, "face_material", np.asarray(self.face_material, np.int64).ravel())
        if self.corner_normals is not None:
            normals = np.asarray(self.corner_normals, np.float64).reshape(-1, 3)
            object.__setattr__(self, "corner_normals", normals)

    @cached_property
    def points(self) -> FloatArray:
        """Positions channel-major, (3, V) contiguous (free when ``positions`` is a ``.T`` view)."""
        return np.ascontiguousarray(self.positions.T)

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def corner_count(self) -> int:
        return len(self.corner_verts)

    @property
    def face_count(self) -> int:
        return len(self.face_starts)

    @cached_property
    def face_sizes(self) -> IntArray:
        """Number of corners of each face."""
        return np.diff(np.append(self.face_starts, self.corner_count))

    @cached_property
    def corner_face(self) -> IntArray:
        """Face index of each corner."""
        return np.repeat(np.arange(self.face_count), self.face_sizes)

    @cached_property
    def next_corner(self) -> IntArray:
        """The corner after each corner around its face (wrapping to the face's first)."""
        nxt = np.arange(1, self.corner_count + 1)
        if self.face_count:
            nxt[self.face_starts + self.face_sizes - 1] = self.face_starts
        return nxt

    @cached_property
    def prev_corner(self) -> IntArray:
        """The corner before each corner around its face."""
        prev = np.arange(-1, self.corner_count - 1)
        if self.face_count:
            prev[self.face_starts] = self.face_starts + self.face_sizes - 1
        return prev

    @cached_property
    def corner_material(self) -> IntArray:
        """Material row of each corner (its face's)."""
        return self.face_material[self.corner_face]

    @cached_property
    def face_centroids(self) -> FloatArray:
        """Mean of each face's vertex positions (where FLAT is evaluated), (F, 3)."""
        if not self.face_count:
            return np.zeros((0, 3))
        sums = np.add.reduceat(np.take(self.points, self.corner_verts, axis=1), self.face_starts, axis=1)
        return (sums / self.face_sizes).T

    def corner_values(self, per_face: np.ndarray) -> np.ndarray:
        """Spread one row per face over the face's corners (each corner gets its face's)."""
        return np.repeat(per_face, self.face_sizes, axis=0)
