"""The triangles that cast shadows, read from the scene once per bake, and each light's share.

Which objects cast shadows (docs/theory.md, "Shadows"; checked against Cycles' bake,
docs/crosschecks.md): those Cycles renders, as the lights that count are (lights.py): the
mesh objects of the view layer and its background sets enabled for render (hidden in the
viewport or not), and the meshes their instancers make (collection instances, Geometry
Nodes, particles) — each only when its Shadow ray visibility (``visible_shadow``) is on.
A light blocks only with its light linking's blocker collection (``LightLinks.blocked_by``),
and casts no shadow at all when its own Cast Shadow (``use_shadow``) is off. Every
triangle is opaque (a material's transparency plays no part).

The triangles are read through ``foreach_get`` (positions, Blender's loop triangles), put in
world space as the surfaces are (``scene.to_world``: the same numbers for the baked object
itself), and handed to the numpy core (``shading.rays``); nothing is written to the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..shading import rays, visibility
from ..shading.lighting import Light
from . import images
from . import scene as read
from .lights import Evaluated, LightLinks, background_sets, enabled_objects, render_layer


def loop_triangle_vertices(mesh) -> np.ndarray:
    """(T, 3) vertex indices of Blender's loop triangles: their corners (``loops``, into a
    uint32 buffer, which bpy fills raw) through the corners' vertices. Reading ``vertices``
    instead takes 60× as long (28 against 0.5 ms for 200k triangles, bpy 5.0.1)."""
    corners, _ = images.triangles(mesh)
    return read.corner_vert_array(mesh)[corners]


@dataclass
class SceneCasters:
    """Every shadow-casting triangle of the scene (``occluders``), the object each belongs to
    (``owner``, an index into ``objects``: original objects), and the notes for the report.
    Ray families are built once per light and kept (``family``)."""

    occluders: rays.Occluders
    owner: np.ndarray
    objects: list
    notes: list[str] = field(default_factory=list)
    _families: dict = field(default_factory=dict)
    _subsets: dict = field(default_factory=dict)

    def blockers(self, links: LightLinks) -> rays.Occluders:
        """The triangles that may shadow a light with these links (its blocker collection)."""
        if links.blockers is None:
            return self.occluders
        mask = np.array([links.blocked_by(obj) for obj in self.objects], bool)
        key = mask.tobytes()
        if key not in self._subsets:
            self._subsets[key] = self.occluders if mask.all() else self.occluders.select(mask[self.owner])
        return self._subsets[key]

    def family(self, index: int, light: Light, links: LightLinks, casts: bool):
        """Light ``index``'s ray family (built on first use), or None when it casts no shadow."""
        if not casts:
            return None
        if index not in self._families:
            self._families[index] = visibility.family(light, self.blockers(links))
        return self._families[index]


def read_casters(scene, view_layer, depsgraph) -> SceneCasters:
    """The shadow-casting triangles of a render of ``view_layer`` (see the module doc)."""
    evaluated = Evaluated(depsgraph)
    points, corners, owner, objects, notes = [], [], [], [], []
    unevaluated: list[str] = []
    seen: set[int] = set()

    def add(obj, mesh, matrix) -> None:
        triangles = loop_triangle_vertices(mesh)
        if not len(triangles):
            return
        offset = sum(len(p) for p in points)
        points.append(read.to_world(read.local_positions(mesh), matrix))
        corners.append(triangles.astype(np.int64) + offset)
        owner.append(np.full(len(triangles), len(objects), np.int64))
        objects.append(obj)

    layers = [view_layer, *(render_layer(s) for s in background_sets(scene))]
    for layer in layers:
        for obj in enabled_objects(layer.layer_collection):
            if obj.as_pointer() in seen or obj.hide_render:
                continue
            seen.add(obj.as_pointer())
            if obj.type != "MESH" or not obj.visible_shadow:
                continue
            held = evaluated.get(obj)
            if held is not None:
                add(obj, held.data, read.world_matrix(held))
            else:  # hidden with the monitor icon: not evaluated, its own mesh where it stands
                if len(obj.modifiers):
                    unevaluated.append(obj.name)
                add(obj, obj.data, read.world_matrix(obj))
    if depsgraph is not None:
        for instance in depsgraph.object_instances:
            if not instance.is_instance or instance.object.type != "MESH":
                continue
            source, parent = instance.object.original, instance.parent
            if source.hide_render or not source.visible_shadow:
                continue
            if parent is None or parent.original.as_pointer() not in seen or parent.original.hide_render:
                continue
            add(source, instance.object.data, np.array(instance.matrix_world, np.float64))
    if unevaluated:
        notes.append(
            f"{', '.join(repr(n) for n in unevaluated)}: hidden in the viewport (monitor icon), so Blender does not "
            "evaluate it: it casts shadows from its mesh without its modifiers"
        )
    if not objects:
        return SceneCasters(rays.Occluders(np.zeros((0, 3)), np.zeros((0, 3), np.int64)), np.zeros(0, np.int64), [],
                            notes)
    occluders = rays.Occluders(np.concatenate(points), np.concatenate(corners))
    return SceneCasters(occluders, np.concatenate(owner), objects, notes)


def radius_note(names: list[str], shadows: list, casting: list[bool]) -> str | None:
    """The report's note when a light that casts shadows has a radius (a sun an angle, an
    area light a size): Cycles softens its shadow, the add-on's are hard."""
    soft = [(name, shadow) for name, shadow, on in zip(names, shadows, casting, strict=True)
            if on and shadow.radius > 0.0]
    if not soft:
        return None
    described = ", ".join(
        f"'{name}' ({np.degrees(s.radius):.3g}°)" if s.what == "angle" else f"'{name}' ({s.what} {s.radius:.3g})"
        for name, s in soft
    )
    return (f"Hard shadows: the light size of {described} is ignored (Cycles would soften the shadow); set it to 0 "
            "to compare with Cycles")
