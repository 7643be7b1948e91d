"""Recompute Normals: face-averaged vertex normals written as the mesh's custom normals.

docs/theory.md, "Normals": computed in world space from the original mesh (custom normals
belong to the original vertices, whatever the modifiers do), then taken back to object
space.
"""

from __future__ import annotations

from .blender import scene as read
from .blender import write
from .blender.node_trees import nodes_within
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


# Modifiers that set the normals after the mesh's own custom normals: what the viewport,
# Cycles and exporters show is theirs there, not the recomputed ones.
NORMAL_MODIFIERS = frozenset({"NORMAL_EDIT", "WEIGHTED_NORMAL"})
# Geometry Nodes that do the same: Smooth by Angle (Shade Auto Smooth's modifier) marks edges
# sharp with Set Shade Smooth, which splits the custom normals there (measured on fandisk: 11 %
# of its corners shown 45° off the recomputed normal, median).
NORMAL_NODES = frozenset({"GeometryNodeSetShadeSmooth", "GeometryNodeSetMeshNormal"})


def later_normal_modifiers(obj) -> list[str]:
    """The enabled modifiers of ``obj`` that change the normals its custom normals give."""
    return [m.name for m in obj.modifiers if (m.show_viewport or m.show_render) and (
        m.type in NORMAL_MODIFIERS
        or (m.type == "NODES" and any(node.bl_idname in NORMAL_NODES for node in nodes_within([m.node_group]))))]
