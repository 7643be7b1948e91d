"""Recompute Normals: face-averaged vertex normals written as the mesh's custom normals.

docs/theory.md, "Normals": computed in world space from the original mesh (custom normals
belong to the original vertices, whatever the modifiers do), then taken back to object
space.
"""

from __future__ import annotations

from .blender import scene as read
from .blender import write
from .errors import BakeError
from .shading.normals import WEIGHTINGS, vertex_normals
from .surface import check_writable


def recompute_object_normals(obj, weighting: str) -> int:
    """Set ``obj``'s mesh's custom normals to its face-averaged normals; returns the count."""
    check_writable(obj)
    if weighting not in WEIGHTINGS:
        raise BakeError(f"'{weighting}' is not one of {', '.join(WEIGHTINGS)}")
    mesh = obj.data
    arrays = read.read_object(obj, mesh)
    normals, _ = vertex_normals(arrays.mesh, weighting, fallback=arrays.fallback_normals)
    local = read.normals_to_object(normals, arrays.matrix)
    if len(local):
        write.set_custom_normals(mesh, local)
    return len(local)
