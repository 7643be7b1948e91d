"""Live re-bake: keep the chosen objects' colour attributes baked while the scene changes.

    change (a coefficient, a light, the camera, the mesh) → note() → one timer → tick()
    → the attribute target (``targets.run``) → the colour attributes, no undo step

- **Noting.** Two sources say that something changed, and both only *note* it (a flag and
  a timer, no work): the ``update`` callbacks of the add-on's own properties (material
  coefficients, a light's ``intensity``, the scene's ambient light, attenuation and
  bake settings; Blender sends no depsgraph update for them, measured on bpy 5.0.1), and
  a ``depsgraph_update_post`` handler for what Blender's own data does (a light's power,
  colour or transform, the camera, the mesh or its object, materials' node trees), and a
  ``frame_change_post`` handler for what the animation does when the frame changes
  (playback, ``frame_set``): Blender sends the frame's updates there only (measured, bpy
  5.0.1: after ``frame_set`` no ``depsgraph_update_post`` runs; the frame's depsgraph lists
  the animated IDs — a keyframed light, a material whose coefficient is keyframed).
- **Coalescing.** The first note registers one ``bpy.app.timers`` callback, :func:`tick`;
  later notes while it waits add nothing, so a slider drag queues no work. The timer waits
  until at least :data:`MIN_INTERVAL` after the end of the last re-bake (one frame at
  60 Hz), then re-bakes once, with the state as it is then.
- **No recursion.** The re-bake writes colour attributes, which Blender reports as a
  geometry update of the mesh. :func:`tick` evaluates the depsgraph itself after writing
  (``view_layer.update()``) while it is ``busy``, and the handler ignores every update it
  is sent while busy: nothing else runs in between, so what it ignores is only its own.
- **No undo steps.** Nothing here calls an operator or pushes an undo step; the writes
  become part of the user's next undo step, as a Python script's edits do.
- **Off.** :func:`stop` removes the depsgraph handler and the timer; it runs when the toggle is
  turned off, when the extension is disabled (``unregister``), before a file is loaded
  (``load_pre``: the objects belong to the file being closed), and when a re-bake fails
  (an object deleted, in Edit Mode, a mesh now shared…; a renamed one is followed), with the message kept
  for the sidebar and printed once. Live is a state of the session, never saved in a
  .blend: a file always opens with it off, so there is nothing to do on ``load_post``.
- **Background mode.** :func:`start` refuses in background mode, where nothing is seen,
  unless a script asks: ``bpy.ops.shading_models.live(action="ON", in_background=True)``.
  Nothing runs timers between a script's lines there, so a script re-bakes what it changed
  with ``bpy.ops.shading_models.live(action="UPDATE")`` (which is :func:`tick`).
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field

import bpy

from .errors import BakeError
from .settings import option_names, scene_options
from .surface import gather, mesh_objects
from .targets import attribute, run

MIN_INTERVAL = 1.0 / 60.0  # seconds between the end of one re-bake and the start of the next
RENDER_WAIT = 0.25  # seconds between looks at whether a render that holds up a re-bake has ended
# Blender data whose every update can change a bake: a material's node tree (Base Color, its
# texture), light and camera data, images a texture reads, collections (objects and lights
# linked or unlinked).
_WATCHED_TYPES = (bpy.types.Material, bpy.types.Light, bpy.types.Camera, bpy.types.NodeTree, bpy.types.Image,
                  bpy.types.Collection)


@dataclass
class Session:
    """One live session: which scene and objects, and the coalescing's state."""

    scene: str
    view_layer: str
    objects: tuple[str, ...]
    uids: tuple[int, ...]  # their session_uid, so a renamed object is still found
    # The scene's session_uid and the view layer's address: what the handler compares, so a
    # renamed scene or layer is still this session's (compared by name, a rename made Live
    # drop every change, then say the scene was gone). The names above are for messages,
    # refreshed at each re-bake, and the fallback where an undo gave the layer a new address.
    scene_uid: int = 0
    view_layer_pointer: int = 0
    meshes: set[int] = field(default_factory=set)  # their meshes' session_uid, refreshed at each re-bake
    camera: str | None = None
    camera_matrix: tuple | None = None  # its world matrix as last baked (a render tags it unmoved)
    dirty: bool = False
    busy: bool = False  # in tick(): the handler ignores the updates it is sent
    noted: float = 0.0  # perf_counter() of the first note since the last re-bake
    finished: float = float("-inf")  # perf_counter() at the end of the last re-bake
    bakes: int = 0
    latency: float | None = None  # seconds from the first note to the attributes written, last re-bake
    stages: dict[str, float] = field(default_factory=dict)  # seconds per part of the last re-bake (make bench)


_session: Session | None = None
_message: str | None = None  # why Live last turned off by itself, for the sidebar


@dataclass
class _SceneContext:
    """What :func:`~.surface.gather` reads from a context, for the session's scene (a
    timer's ``bpy.context`` has whatever window's scene, or none)."""

    scene: object
    view_layer: object

    def evaluated_depsgraph_get(self):
        return self.view_layer.depsgraph  # evaluated: tick() updates the view layer first


def session() -> Session | None:
    """The running session, or None when Live is off."""
    return _session


def message() -> str | None:
    """Why Live turned itself off last (None after a clean start or stop)."""
    return _message


def is_on(scene) -> bool:
    return _session is not None and _session.scene_uid == scene.session_uid


def options(scene) -> attribute.AttributeOptions:
    """The colour bake Live keeps current: every attribute option the sidebar's settings hold
    (never its preview material, which changes material slots and is a one-off: press Bake
    Shading for it); the others at their defaults."""
    values = scene_options(scene.shading_models, option_names(attribute.TARGET.options))
    values["preview_material"] = False
    return attribute.TARGET.options(**values)


def start(context, in_background: bool = False) -> Session:
    """Turn Live on for the selected mesh objects of ``context``'s scene: bake them once now
    (so a problem is said at once and Live stays off), then watch. Raises :class:`BakeError`."""
    global _session, _message
    if bpy.app.background and not in_background:
        raise BakeError(
            "Live stays off in background mode, where nothing is seen; a script asks for it with "
            "bpy.ops.shading_models.live(action='ON', in_background=True)"
        )
    if context.mode != "OBJECT":
        raise BakeError("Live re-bakes in Object Mode: leave Edit Mode (or the current mode) first")
    meshes, _ = mesh_objects(context.selected_objects)
    if not meshes:
        raise BakeError("Select the mesh objects Live should keep baked")
    stop()
    candidate = Session(context.scene.name, context.view_layer.name, tuple(o.name for o in meshes),
                        tuple(o.session_uid for o in meshes), context.scene.session_uid,
                        context.view_layer.as_pointer(), dirty=True, noted=time.perf_counter())
    _rebake(candidate)  # raises: Live is not on yet
    _session, _message = candidate, None
    _install()
    _redraw()
    return candidate


def stop(reason: str | None = None) -> None:
    """Turn Live off: handlers and timer removed. ``reason``: why, when it was not asked for."""
    global _session, _message
    _uninstall()
    was_on, _session = _session is not None, None
    _message = reason
    if reason is not None:
        print(f"Shading Models: Live turned off: {reason}", flush=True)
    if was_on:
        _redraw()


def toggle(context, scene, on: bool) -> None:
    """The sidebar's toggle: a failure to start is kept as the message, not raised (a
    property's setter has no report)."""
    global _message
    if not on:
        stop()
        return
    if is_on(scene):
        return
    if scene != getattr(context, "scene", None):  # start() takes the context's scene and its selection
        _message = f"Live keeps the scene in view baked: switch to '{scene.name}' first"
        print(f"Shading Models: Live: {_message}", flush=True)
        _redraw()
        return
    try:
        start(context)
    except BakeError as error:
        _message = str(error)
        print(f"Shading Models: Live: {error}", flush=True)
        _redraw()


def toggle_get(settings) -> bool:
    """The scene's ``shading_models.live``: whether Live runs for this scene (never stored)."""
    return is_on(settings.id_data)


def toggle_set(settings, on: bool) -> None:
    toggle(bpy.context, settings.id_data, on)


def note() -> None:
    """Something a bake reads changed: re-bake once, soon (no work here)."""
    live = _session
    if live is None or live.busy:
        return
    if not live.dirty:
        live.dirty, live.noted = True, time.perf_counter()
    if not bpy.app.timers.is_registered(tick):
        wait = max(0.0, live.finished + MIN_INTERVAL - time.perf_counter())
        bpy.app.timers.register(tick, first_interval=wait)


def property_changed(_self, _context) -> None:
    """``update`` callback of the add-on's properties that a bake reads."""
    note()


@bpy.app.handlers.persistent
def on_depsgraph_update(scene, depsgraph) -> None:
    """Note whether an update touches what the live bake reads; nothing more."""
    _note_updates(scene, depsgraph)


@bpy.app.handlers.persistent
def on_frame_change(scene, depsgraph) -> None:
    """A new frame: note whether the animation touched what the live bake reads."""
    _note_updates(scene, depsgraph)


def _note_updates(scene, depsgraph) -> None:
    live = _session
    if live is None or live.busy or scene.session_uid != live.scene_uid or not _is_layer(depsgraph.view_layer, live):
        return
    if depsgraph.mode != "VIEWPORT":  # a render's own depsgraph, built from what Live already baked
        return
    if (scene.camera.name if scene.camera else None) != live.camera:
        note()
        return
    for update in depsgraph.updates:
        if _matters(update.id, live) or (isinstance(update.id, bpy.types.Scene) and _left_the_layer(depsgraph, live)):
            note()
            return


def _is_layer(view_layer, live: Session) -> bool:
    """Whether ``view_layer`` is the session's: by address, else (an undo gives it a new one) by name."""
    return view_layer.as_pointer() == live.view_layer_pointer or view_layer.name == live.view_layer


def _left_the_layer(depsgraph, live: Session) -> bool:
    """A scene update (a collection excluded, an object unlinked): is a live object no
    longer in the view layer? Then the re-bake says so, and Live turns off."""
    objects = depsgraph.view_layer.objects
    return any(objects.get(name) is None for name in live.objects)


def _matters(evaluated, live: Session) -> bool:
    data = evaluated.original
    if isinstance(data, bpy.types.Object):
        if data.type == "CAMERA" and data.name == live.camera:  # the viewer: only where it is counts
            return _matrix(evaluated) != live.camera_matrix
        # the live objects (by session_uid: a renamed one too), lights, cameras, and instancers
        return data.session_uid in live.uids or data.type in ("LIGHT", "CAMERA") or data.instance_type == "COLLECTION"
    if isinstance(data, bpy.types.Mesh):
        return data.session_uid in live.meshes
    return isinstance(data, _WATCHED_TYPES)


def _find(name: str, uid: int):
    """The session's object by name, else (renamed) by its session_uid; BakeError if deleted."""
    obj = bpy.data.objects.get(name)
    if obj is None or obj.session_uid != uid:
        obj = next((o for o in bpy.data.objects if o.session_uid == uid), None)  # objects, not vertices
    if obj is None or obj.type != "MESH":
        raise BakeError(f"the mesh object '{name}' is gone")
    return obj


def _matrix(obj) -> tuple:
    return tuple(tuple(row) for row in obj.matrix_world)


@bpy.app.handlers.persistent
def on_load_pre(*_args) -> None:
    """The objects belong to the file being closed: Live ends with it. (Installed for as long
    as the extension is enabled: removing it here, from the list Blender is walking, would
    make Blender skip the next add-on's handler.)"""
    stop()


def tick() -> float | None:
    """Re-bake once if anything was noted (what the timer calls); a failure turns Live off
    with its message. Returns None, so the timer runs once per registration, or, while a
    render runs, the seconds after which the timer calls again."""
    live = _session
    if live is None or not live.dirty or live.busy:
        return None
    if bpy.app.is_job_running("RENDER"):  # a render is reading the meshes: write after it
        return RENDER_WAIT
    if bpy.app.timers.is_registered(tick):  # called by hand (a script, a test): the timer's work is done here
        bpy.app.timers.unregister(tick)  # (from the timer itself: only tagged, as returning None does)
    try:
        _rebake(live)
    except BakeError as error:
        stop(str(error))
    except Exception as error:  # a bug: said once, and Live stops instead of failing every frame
        traceback.print_exc()
        stop(f"the re-bake failed: {type(error).__name__}: {error}")
    return None


def _rebake(live: Session) -> None:
    """Evaluate the scene, bake the session's objects through the attribute target, and
    consume the depsgraph updates of its own writes while busy."""
    live.busy = True
    try:
        scene = next((s for s in bpy.data.scenes if s.session_uid == live.scene_uid), None)
        view_layer = next((layer for layer in scene.view_layers if _is_layer(layer, live)), None) if scene else None
        if scene is None:
            raise BakeError(f"the scene '{live.scene}' is gone")
        if view_layer is None:
            raise BakeError(f"the view layer '{live.view_layer}' of the scene '{scene.name}' is gone")
        live.scene, live.view_layer, live.view_layer_pointer = scene.name, view_layer.name, view_layer.as_pointer()
        started = time.perf_counter()
        view_layer.update()  # the latest state: changes flushed now are in this bake
        live.dirty = False
        evaluated = time.perf_counter()
        objects = [_find(name, uid) for name, uid in zip(live.objects, live.uids, strict=True)]
        live.objects = tuple(obj.name for obj in objects)
        for obj in objects:
            if scene.objects.get(obj.name) is None:
                raise BakeError(f"'{obj.name}' is no longer in the scene '{scene.name}'")
            if view_layer.objects.get(obj.name) is None:
                raise BakeError(f"'{obj.name}' is not in the view layer '{view_layer.name}' (its collection is "
                                "excluded from it)")
            if obj.mode != "OBJECT":
                mode = obj.mode.replace("_", " ").title()
                raise BakeError(f"'{obj.name}' is in {mode} Mode; turn Live on again in Object Mode")
        live.meshes = {obj.data.session_uid for obj in objects}
        live.camera = scene.camera.name if scene.camera else None
        live.camera_matrix = _matrix(scene.camera.evaluated_get(view_layer.depsgraph)) if scene.camera else None
        inputs = gather(_SceneContext(scene, view_layer), objects)
        gathered = time.perf_counter()
        bake = run(attribute.TARGET, inputs, options(scene))
        if bake.failures:
            raise BakeError("; ".join(bake.failures))
        written = time.perf_counter()
        live.latency = written - live.noted
        view_layer.update()  # our own writes, evaluated while busy, so the handler ignores them
        live.bakes += 1
        stages = {"evaluate": evaluated - started, "gather": gathered - evaluated}
        for result in bake.results:
            for stage, seconds in result.stages.items():
                stages[stage] = stages.get(stage, 0.0) + seconds
        live.stages = {**stages, "own update": time.perf_counter() - written}
    finally:
        live.busy = False
        live.finished = time.perf_counter()


def _install() -> None:
    for kind, function in _HANDLERS:
        handlers = getattr(bpy.app.handlers, kind)
        if function not in handlers:
            handlers.append(function)


def _uninstall() -> None:
    for kind, function in _HANDLERS:
        handlers = getattr(bpy.app.handlers, kind)
        while function in handlers:
            handlers.remove(function)
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)


def _redraw() -> None:
    """Show the toggle's new state in the sidebar (a property with a getter is not watched)."""
    window_manager = bpy.context.window_manager
    for window in window_manager.windows if window_manager is not None else ():
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


# Installed while Live is on.
_HANDLERS = (("depsgraph_update_post", on_depsgraph_update), ("frame_change_post", on_frame_change))


def register() -> None:
    if on_load_pre not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(on_load_pre)


def unregister() -> None:
    stop()
    while on_load_pre in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(on_load_pre)
