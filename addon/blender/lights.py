"""Read the scene's lights, ambient light, attenuation and camera into the core's :class:`Lighting`.

Which lights count (docs/theory.md, "Which lights count"): those Blender's own bake (Cycles) counts, that
is the lights of the scene as a *render* evaluates it. Measured with bpy 5.0.1 (Cycles
vertex bakes and the viewport depsgraph, docs/theory.md "Which lights count"):

- counted: a light enabled for render, wherever the viewport hides it (eye icon
  ``hide_set``, monitor icon ``hide_viewport``, on the light, its collection or the
  layer collection), lights in linked (library) collections, and lights inside
  collection instances (nested too), at the instancer's matrix × the light's matrix
  shifted by the collection's instance offset;
- not counted: ``hide_render`` on the light, on a collection on its path, or on the
  instancing object; a collection excluded from the view layer; a light whose Diffuse and
  Glossy ray visibility are both off (Cycles then lights nothing with it; with one of them
  off the add-on counts the light and says that Cycles lights only the other term);
- the lights of the scene's background sets count too, recursively, each set through the
  view layer it renders with; a light's light linking (its receiver collection) decides
  which objects it lights, per object (``SceneLighting.for_object``); its blocker
  collection is read alongside, for shadows (``LightLinks.blocked_by``).

The context's depsgraph is a viewport one and Python cannot build a render one, so it
cannot be asked which lights render: it leaves out what the viewport hides with the
monitor icon and keeps what is disabled for render. So the render rule is applied here to
the original data (layer collections, collections, instancers), and the depsgraph serves
only for the evaluated matrix and light data of each light it holds. A light it does not
hold (hidden with the monitor icon, itself or through a collection) is placed from its own
transform and its parents'; its constraints and animation are not evaluated, which is said
in a warning when it has any.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import bpy
import numpy as np

from ..shading.illumination import Light, Lighting, Viewer
from .node_trees import nodes_within

# Blender stops instancing collections inside instanced collections at this depth
# (MAX_DUPLI_RECUR in object_dupli.cc).
MAX_INSTANCE_DEPTH = 8

KINDS = ("POINT", "SUN", "SPOT", "AREA")


@dataclass(frozen=True)
class LinkSet:
    """A light's receiver or blocker collection as Blender resolves it
    (``depsgraph_light_linking.cc``; measured against Cycles' bake, docs/crosschecks.md):
    an object directly in the collection has its own Include/Exclude state, an object in a
    child collection (at any depth) the state of that first-level child; an object reached
    twice takes the last state, children before the collection's own objects. When any
    object ends up included, only included objects are in the set; else every object
    but the excluded ones (an empty collection holds everyone)."""

    states: dict[int, bool]  # original object pointer → included
    any_included: bool

    def __contains__(self, obj) -> bool:
        state = self.states.get(obj.original.as_pointer())
        return (not self.any_included) if state is None else state


@dataclass(frozen=True)
class LightLinks:
    """One light's light linking (Blender 4.0+): the objects it lights (``receivers``) and
    those that may shadow it (``blockers``, for shadows); None: every object."""

    receivers: LinkSet | None = None
    blockers: LinkSet | None = None

    def lights(self, obj) -> bool:
        return self.receivers is None or obj in self.receivers

    def blocked_by(self, obj) -> bool:
        return self.blockers is None or obj in self.blockers


@dataclass(frozen=True)
class LightShadow:
    """What of one light's own settings shadows read: ``casts`` (the light's Cast Shadow,
    ``use_shadow``) and ``radius``, the size that softens its shadow in Cycles (a point or
    spot light's radius, a sun's angle in radians, an area light's larger side), which the
    add-on's hard shadows ignore."""

    casts: bool = True
    radius: float = 0.0
    what: str = "radius"  # "radius", "angle", "size": how the bake's note names it


def light_shadow(data) -> LightShadow:
    """:class:`LightShadow` of a light's (evaluated) data."""
    if data.type == "SUN":
        return LightShadow(bool(data.use_shadow), float(data.angle), "angle")
    if data.type == "AREA":
        size = max(data.size, data.size_y) if data.shape in ("RECTANGLE", "ELLIPSE") else data.size
        return LightShadow(bool(data.use_shadow), float(size), "size")
    return LightShadow(bool(data.use_shadow), float(data.shadow_soft_size))


@dataclass
class SceneLighting:
    """The scene's lights and camera, before a mesh's materials are added.

    ``light_names``: the lights counted, in the order of ``lighting.lights``; a light
    inside a collection instance is named with its instancers, ``"Empty › Light"``, a
    light of a background set with its scene, ``"Set › Light"``.
    ``viewer_problem``: why there is no viewer (``lighting.viewer`` is None), as the
    start of a sentence (see :func:`missing_viewer_reason`), or None when there is one.
    ``links``: each light's light linking, and ``shadows`` its own shadow settings, in
    the same order.
    """

    lighting: Lighting
    warnings: list[str]
    light_names: list[str] = field(default_factory=list)
    viewer_problem: str | None = None
    links: list[LightLinks] = field(default_factory=list)
    shadows: list[LightShadow] = field(default_factory=list)  # each light's own shadow settings, in the same order

    def for_object(self, obj) -> Lighting:
        """The lighting of ``obj``: only the lights light linking lets light it (as Cycles)."""
        if all(link.receivers is None for link in self.links):
            return self.lighting
        lights = tuple(light for light, link in zip(self.lighting.lights, self.links, strict=True) if link.lights(obj))
        return replace(self.lighting, lights=lights)

    def unlit(self, objects) -> dict[str, list[str]]:
        """Light name → the names of ``objects`` that light linking keeps it from lighting."""
        out: dict[str, list[str]] = {}
        for name, link in zip(self.light_names, self.links, strict=True):
            left_out = [obj.name for obj in objects if not link.lights(obj)]
            if left_out:
                out[name] = left_out
        return out


@dataclass(frozen=True)
class _Found:
    obj: object  # the original light object
    matrix: np.ndarray | None  # world matrix for an instance; None: the object's own
    name: str


def read_lighting(scene, view_layer, depsgraph) -> SceneLighting:
    """Lights (those a render of ``view_layer`` counts), ambient, attenuation, camera."""
    settings = scene.shading_models
    warnings: list[str] = []
    lights: list[Light] = []
    names: list[str] = []
    area_lights: list[str] = []
    unevaluated: list[str] = []
    evaluated = Evaluated(depsgraph)
    one_ray: list[str] = []
    links: list[LightLinks] = []
    shadows: list[LightShadow] = []
    instancers: list = []

    def add(obj, data, matrix: np.ndarray, name: str) -> None:
        if not (obj.visible_diffuse and obj.visible_glossy):
            one_ray.append(name)
        color = tuple(float(c) * data.shading_models.intensity for c in data.color)
        kind = data.type if data.type in KINDS else "POINT"
        if kind == "AREA":
            area_lights.append(name)
        spot = {"spot_size": data.spot_size, "spot_blend": data.spot_blend, "spot_frame": _stretch(matrix)} if kind == "SPOT" else {}
        lights.append(
            Light(kind=kind, color=color, position=tuple(matrix[:3, 3]), axis=tuple(matrix[:3, 2]), **spot)
        )
        names.append(name)
        links.append(light_links(obj))
        shadows.append(light_shadow(data))

    for found in render_lights(scene, view_layer, evaluated, instancers):
        obj = found.obj
        held = evaluated.get(obj)
        if held is not None:
            data = held.data
            own = np.array(held.matrix_world, np.float64)
        else:
            data = obj.data
            own = _unevaluated_world(obj, evaluated)
            if _has_motion(obj) and obj.name not in unevaluated:
                unevaluated.append(obj.name)
        add(obj, data, own if found.matrix is None else found.matrix @ own, found.name)
    if instancers:
        for light, data, matrix, name in instanced_lights(depsgraph, instancers):
            add(light, data, matrix, name)
        warnings.extend(viewport_only_warnings(instancers))
    if area_lights:
        warnings.append(_area_warning(area_lights))
    if unevaluated:
        warnings.append(_unevaluated_warning(unevaluated))
    if one_ray:
        warnings.append(
            f"{', '.join(repr(n) for n in one_ray)}: Diffuse or Glossy ray visibility is off, so Cycles lights only "
            "the other term; the add-on's equation counts both (turn both off to leave a light out)"
        )
    if not lights:
        warnings.append("No lights enabled for render: ambient light only")
    viewer, problem = read_viewer(scene, evaluated)
    ambient = tuple(float(c) * settings.ambient_intensity for c in settings.ambient_color)
    lighting = Lighting(lights=tuple(lights), ambient=ambient, attenuation=tuple(settings.attenuation), viewer=viewer)
    return SceneLighting(lighting, warnings, names, problem, links, shadows)


def _stretch(matrix: np.ndarray) -> tuple | None:
    """The inverse of a spot's world 3×3 matrix when its axes' lengths differ (a stretched
    cone, as Cycles renders it; measured: spot_size 0.6 scaled (3, 1, 1) lights 36 × 13
    pixels against 14 × 12), else None: a round cone (a uniform scale changes nothing)."""
    linear = np.asarray(matrix, np.float64)[:3, :3]
    gram = linear.T @ linear  # a rotation times a uniform scale: a multiple of the identity
    size = np.trace(gram) / 3.0
    if size <= 0.0 or np.abs(gram - size * np.eye(3)).max() <= 1e-6 * size or abs(np.linalg.det(linear)) <= 0.0:
        return None
    return tuple(map(tuple, np.linalg.inv(linear)))


# --- which lights a render counts ----------------------------------------------------------


def render_lights(scene, view_layer, evaluated: Evaluated, instancers: list | None = None) -> Iterator[_Found]:
    """Every light a render of ``view_layer`` of ``scene`` counts, each instance once (see
    the module doc), then those of the scene's background sets (``Scene.background_set``,
    recursively), each set through the view layer it renders with (:func:`render_layer`).
    An object in several of them counts once.

    ``evaluated`` only places collection instances (their instancers' evaluated matrices).
    ``instancers`` receives the view layer's objects enabled for render that instance
    lights otherwise (particles, vertex or face instancing, Geometry Nodes:
    :class:`_InstancingScan`), whose lights :func:`instanced_lights` reads.
    """
    seen: set[int] = set()
    scan = _InstancingScan() if instancers is not None else None
    for owner, layer in [(None, view_layer), *((s, render_layer(s)) for s in background_sets(scene))]:
        for obj in enabled_objects(layer.layer_collection):
            if obj.as_pointer() in seen:
                continue
            seen.add(obj.as_pointer())
            name = obj.name if owner is None else f"{owner.name} › {obj.name}"
            if scan is not None and owner is None and obj.type != "LIGHT" and not obj.hide_render \
                    and scan.instances_lights(obj):
                instancers.append(obj)
            yield from _lights_of(obj, None, name, evaluated, 0)


def background_sets(scene) -> list:
    """The scene's background set, its set, and so on (each once: Blender refuses a loop,
    and a file could still hold one)."""
    sets, seen = [], {scene.as_pointer()}
    current = scene.background_set
    while current is not None and current.as_pointer() not in seen:
        seen.add(current.as_pointer())
        sets.append(current)
        current = current.background_set
    return sets


def render_layer(scene):
    """The view layer a background set renders with: its first one enabled for render
    ("Use for Rendering"), else its first (``BKE_view_layer_default_render``; measured:
    Cycles lit the bake with a set's second layer when the first was not for rendering)."""
    return next((layer for layer in scene.view_layers if layer.use), scene.view_layers[0])


def light_links(obj) -> LightLinks:
    """``obj``'s receiver and blocker collections (Object → Shading → Light Linking)."""
    linking = getattr(obj, "light_linking", None)
    if linking is None:
        return LightLinks()
    return LightLinks(_link_set(linking.receiver_collection), _link_set(linking.blocker_collection))


def _link_set(collection) -> LinkSet | None:
    """:class:`LinkSet` of a light linking collection (its rules are in the class's doc)."""
    if collection is None:
        return None
    states: dict[int, bool] = {}
    for child, entry in zip(collection.children, collection.collection_children, strict=True):
        included = entry.light_linking.link_state == "INCLUDE"
        for obj in child.all_objects:
            states[obj.as_pointer()] = included
    for obj, entry in zip(collection.objects, collection.collection_objects, strict=True):
        states[obj.as_pointer()] = entry.light_linking.link_state == "INCLUDE"
    return LinkSet(states, any(states.values()))


def enabled_objects(layer_collection) -> list:
    """Objects of the view layer enabled for render, each once, in outliner order."""
    seen: set[int] = set()
    objects: list = []

    def visit(layer):
        if layer.exclude or layer.collection.hide_render:
            return  # and the whole subtree with it, as in Blender
        _add_objects(layer.collection, seen, objects)
        for child in layer.children:
            visit(child)

    visit(layer_collection)  # the scene collection can be neither excluded nor disabled
    return objects


def _collection_objects(collection) -> list:
    """Objects of an instanced collection and its children enabled for render, each once."""
    seen: set[int] = set()
    objects: list = []

    def visit(coll):
        if coll.hide_render:
            return
        _add_objects(coll, seen, objects)
        for child in coll.children:
            visit(child)

    visit(collection)
    return objects


def _add_objects(collection, seen: set[int], objects: list) -> None:
    for obj in collection.objects:
        key = obj.as_pointer()
        if key not in seen:
            seen.add(key)
            objects.append(obj)


def _lights_of(obj, placement, name: str, evaluated: Evaluated, depth: int) -> Iterator[_Found]:
    """``obj`` itself if it is a light, or the lights it instances.

    ``placement`` is None for an object of the view layer, else the matrix that takes an
    instanced collection's space to the world (instancers' matrices and offsets).
    """
    if obj.hide_render:
        return
    if obj.type == "LIGHT":
        # Ray visibility: with both Diffuse and Glossy off no surface sees the light in Cycles.
        # A child of a vertex or face instancer renders only as its instances (instanced_lights).
        if (obj.visible_diffuse or obj.visible_glossy) and not _instanced_child(obj):
            yield _Found(obj, placement, name)
        return
    collection = obj.instance_collection if obj.instance_type == "COLLECTION" else None
    if collection is None or depth >= MAX_INSTANCE_DEPTH:
        return
    offset = np.eye(4)
    offset[:3, 3] = -np.array(collection.instance_offset, np.float64)
    inner = _world(obj, evaluated) @ offset
    if placement is not None:
        inner = placement @ inner
    for child in _collection_objects(collection):
        yield from _lights_of(child, inner, f"{name} › {child.name}", evaluated, depth + 1)


# --- lights instanced by particles, vertices, faces, Geometry Nodes -------------------------

VERTEX_INSTANCING = ("VERTS", "FACES")


def _instanced_child(obj) -> bool:
    return obj.parent is not None and obj.parent.instance_type in VERTEX_INSTANCING


class _InstancingScan:
    """Which objects instance lights other than through a collection instance, judged from
    their settings (their instances are read from the depsgraph, which costs ~2 µs an
    instance: 200 ms for a scatter of 100k, so only where a light can be among them)."""

    def __init__(self) -> None:
        self._particles = bool(bpy.data.particles)
        self._geometry_nodes = any(group.bl_idname == "GeometryNodeTree" for group in bpy.data.node_groups)

    def instances_lights(self, obj) -> bool:
        if obj.instance_type in VERTEX_INSTANCING:
            return any(child.type == "LIGHT" for child in obj.children)
        if self._particles and any(_particles_instance_lights(ps.settings) for ps in obj.particle_systems):
            return True
        if self._geometry_nodes:
            return any(self._modifier_instances_lights(m) for m in obj.modifiers if m.type == "NODES")
        return False

    def _modifier_instances_lights(self, modifier) -> bool:
        tree = modifier.node_group
        if tree is None:
            return False
        for item in tree.interface.items_tree:  # an object or collection given in the modifier's panel
            if getattr(item, "in_out", None) == "INPUT" and item.socket_type in ("NodeSocketObject", "NodeSocketCollection"):
                if _holds_light(modifier.get(item.identifier)):
                    return True
        # an Object Info or Collection Info (any unlinked object or collection socket) in it, or in its groups
        return any(socket.type in ("OBJECT", "COLLECTION") and _holds_light(socket.default_value)
                   for node in nodes_within([tree]) for socket in node.inputs if not socket.is_linked)


def _particles_instance_lights(settings) -> bool:
    if settings.render_type == "OBJECT":
        return _holds_light(settings.instance_object)
    if settings.render_type == "COLLECTION":
        return _holds_light(settings.instance_collection)
    return False


def _holds_light(value) -> bool:
    """True for a light object, or a collection with one among all its objects."""
    if isinstance(value, bpy.types.Object):
        return value.type == "LIGHT"
    if isinstance(value, bpy.types.Collection):
        return any(obj.type == "LIGHT" for obj in value.all_objects)
    return False


def instanced_lights(depsgraph, instancers: list) -> Iterator[tuple]:
    """(light, evaluated light data, world matrix, name) of every light the depsgraph
    instances from ``instancers``, named after the instancer and numbered: "Emitter › Lamp 3"."""
    if depsgraph is None:
        return
    wanted = {obj.as_pointer() for obj in instancers}
    numbers: dict[tuple[str, str], int] = {}
    for instance in depsgraph.object_instances:
        if not instance.is_instance or instance.object.type != "LIGHT" or instance.parent is None:
            continue
        instancer = instance.parent.original
        if instancer.as_pointer() not in wanted:
            continue
        light = instance.object.original
        if not (light.visible_diffuse or light.visible_glossy):
            continue
        key = (instancer.name, light.name)
        numbers[key] = numbers.get(key, 0) + 1
        yield light, instance.object.data, np.array(instance.matrix_world, np.float64), \
            f"{instancer.name} › {light.name} {numbers[key]}"


def viewport_only_warnings(instancers: list) -> list[str]:
    """What the viewport's depsgraph leaves out of a render's instances: a modifier shown
    for render but not in the viewport, particles shown at less than 100 % there."""
    notes = []
    for obj in instancers:
        hidden = [m.name for m in obj.modifiers if m.type in ("NODES", "PARTICLE_SYSTEM") and m.show_render
                  and not m.show_viewport]
        fewer = [ps.name for ps in obj.particle_systems if ps.settings.display_percentage < 100]
        if hidden:
            notes.append(f"'{obj.name}': the modifier {', '.join(repr(n) for n in hidden)} is off in the viewport, so "
                         "the lights it instances for render are not read (the add-on reads instances as the viewport "
                         "has them): show it in the viewport")
        if fewer:
            notes.append(f"'{obj.name}': the particles {', '.join(repr(n) for n in fewer)} show less than 100 % in "
                         "the viewport, so fewer instanced lights are read than render (Viewport Display › Amount)")
    return notes


# --- world matrices --------------------------------------------------------------------------


class Evaluated:
    """The objects a depsgraph has evaluated, looked up by original object.

    ``evaluated_get`` is no test of that: for a light in a collection instance hidden with
    the monitor icon it returns a copy that claims ``is_evaluated`` but was never
    evaluated (its matrix is zero; measured, bpy 5.0.1). Membership of ``depsgraph.ids``
    is: it holds every object evaluated, those hidden with the eye icon and those inside
    collection instances included (``depsgraph.objects`` leaves both out).
    """

    def __init__(self, depsgraph):
        self.depsgraph = depsgraph
        self._held = {
            id_.original.as_pointer() for id_ in depsgraph.ids if getattr(id_, "id_type", None) == "OBJECT"
        } if depsgraph is not None else set()

    def get(self, obj):
        """The evaluated ``obj``, or None when the depsgraph did not evaluate it."""
        if obj.as_pointer() not in self._held:
            return None
        return obj.evaluated_get(self.depsgraph)


def _world(obj, evaluated: Evaluated) -> np.ndarray:
    """``obj``'s world matrix: evaluated when the depsgraph holds it, else from its transform."""
    held = evaluated.get(obj)
    if held is not None:
        return np.array(held.matrix_world, np.float64)
    return _unevaluated_world(obj, evaluated)


def _unevaluated_world(obj, evaluated: Evaluated) -> np.ndarray:
    """World matrix of an object the depsgraph does not hold: parent × parent inverse × basis.

    Its stored ``matrix_world`` is whatever an earlier evaluation left (the identity for a
    light that was never shown), so it is rebuilt from the transform. A parent other than
    an object (a bone, vertices) cannot be followed without evaluation: the stored matrix
    is kept then.
    """
    basis = np.array(obj.matrix_basis, np.float64)
    parent = obj.parent
    if parent is None:
        return basis
    if obj.parent_type != "OBJECT":
        return np.array(obj.matrix_world, np.float64)
    return _world(parent, evaluated) @ np.array(obj.matrix_parent_inverse, np.float64) @ basis


def _has_motion(obj) -> bool:
    """True when an unevaluated placement may differ from what a render shows."""
    animation = obj.animation_data
    animated = animation is not None and (animation.action is not None or len(animation.drivers) > 0)
    return animated or len(obj.constraints) > 0 or (obj.parent is not None and obj.parent_type != "OBJECT")


# --- the viewer ----------------------------------------------------------------------------------


def missing_viewer_reason(scene) -> str | None:
    """Why the scene has no viewer for ``V``, as the start of a sentence; None when it has one.

    "The scene has no camera", or "The scene camera 'Empty' is an EMPTY, not a camera"
    (Blender lets any object be the scene camera; only a camera has a lens to view through).
    """
    camera = scene.camera
    if camera is None:
        return "The scene has no camera"
    if camera.type != "CAMERA":
        return f"The scene camera '{camera.name}' is {'an' if camera.type[0] in 'AEIOU' else 'a'} {camera.type}, not a camera"
    return None


def specular_viewer_error(reason: str, object_name: str, default_material: bool = False) -> str:
    """The bake's error when a material of ``object_name`` has ks > 0 and there is no viewer
    (``default_material``: the object has no material, so the default's ks 0.5 applies)."""
    remedy = "add a camera to view it from" if "no camera" in reason else "make a camera the scene camera"
    if default_material:
        return (
            f"{reason}, and '{object_name}' has no material, so it uses the default material (ks 0.5), which has "
            f"a specular term: {remedy}, or give it a material with ks 0"
        )
    return (
        f"{reason}, and '{object_name}' has a material with a specular term (ks > 0): {remedy}, or set ks to 0"
    )


def preview_camera_error(reason: str) -> str:
    """The preview's error when the scene camera cannot be looked through."""
    if "no camera" in reason:
        return "The preview looks through the scene camera: add a camera and make it active"
    return f"{reason}: the preview looks through the scene camera; make a camera the scene camera"


def read_viewer(scene, evaluated: Evaluated) -> tuple[Viewer | None, str | None]:
    """The viewer from the scene camera, or None and the reason (:func:`missing_viewer_reason`)."""
    problem = missing_viewer_reason(scene)
    if problem is not None:
        return None, problem
    camera = scene.camera
    matrix = _world(camera, evaluated)
    if camera.data.type == "ORTHO":
        return Viewer(direction=tuple(matrix[:3, 2])), None
    return Viewer(position=tuple(matrix[:3, 3])), None


# --- messages ------------------------------------------------------------------------------------


def _listed(names: list[str]) -> str:
    quoted = [f"'{name}'" for name in names]
    return quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} and {quoted[-1]}"


def _unevaluated_warning(names: list[str]) -> str:
    if len(names) == 1:
        return (
            f"The light {_listed(names)} is hidden in the viewport (monitor icon), so Blender does not "
            "evaluate it: it is lit from its own transform, without its constraints, drivers or animation"
        )
    return (
        f"The lights {_listed(names)} are hidden in the viewport (monitor icon), so Blender does not "
        "evaluate them: they are lit from their own transforms, without their constraints, drivers or animation"
    )


def _area_warning(names: list[str]) -> str:
    if len(names) == 1:
        return f"The area light {_listed(names)} is lit as a point light at its centre"
    return f"The area lights {_listed(names)} are lit as point lights at their centres"
