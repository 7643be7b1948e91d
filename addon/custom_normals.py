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
        m.type in NORMAL_MODIFIERS or (m.type == "NODES" and m.node_group is not None and _sets_normals(m.node_group)))]


def _sets_normals(tree, seen: set[int] | None = None) -> bool:
    seen = seen if seen is not None else set()
    if tree.as_pointer() in seen:
        return False
    seen.add(tree.as_pointer())
    return any(node.bl_idname in NORMAL_NODES or (node.type == "GROUP" and node.node_tree is not None
                                                   and _sets_normals(node.node_tree, seen))
               for node in tree.nodes)
