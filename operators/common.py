"""What the operators share: the selection, edit mode, progress, running a target and its reports."""

from __future__ import annotations

import contextlib
import os
import traceback

import bpy

from ..addon.errors import BakeError
from ..addon.surface import Inputs, gather, mesh_objects
from ..addon.targets import Target, run
from ..addon.targets.base import plural


def selected_objects(context) -> list:
    """The selection, plus the active object when it is in edit mode."""
    objects = list(context.selected_objects)
    active = context.active_object
    if active is not None and active.mode == "EDIT" and active not in objects:
        objects.append(active)
    return objects


def allowed(cls, reason: str | None) -> bool:
    """A ``poll`` result: True when there is no ``reason`` against, else False with the reason shown."""
    if reason is not None:
        cls.poll_message_set(reason)
    return reason is None


def poll_selected_meshes(cls, context) -> bool:
    """Shared ``poll``: a mesh must be selected, in object or edit mode."""
    if context.mode not in ("OBJECT", "EDIT_MESH"):
        cls.poll_message_set("Switch to Object or Edit Mode")
        return False
    meshes, _ = mesh_objects(selected_objects(context))
    if not meshes:
        cls.poll_message_set("Select at least one mesh object")
        return False
    return True


@contextlib.contextmanager
def object_mode(context):
    """Leave edit mode for the duration, so edit-mode geometry is in the mesh and writes stick."""
    was_edit = context.mode == "EDIT_MESH"
    if was_edit:
        bpy.ops.object.mode_set(mode="OBJECT")
    try:
        yield
    finally:
        if was_edit:
            bpy.ops.object.mode_set(mode="EDIT")


# Progress lines in background mode are for the command line, which asks for them (unless
# --quiet) through this variable; a Python script calling the operators gets none unless
# it sets it to 1 too. The UI shows its progress indicator either way.
PROGRESS_VARIABLE = "SHADING_MODELS_PROGRESS"


class Progress:
    """The UI's progress indicator, or, when asked for (``PROGRESS_VARIABLE``), printed lines
    in background mode (where the indicator is a no-op)."""

    def __init__(self, context, total: int, title: str):
        self.window_manager = context.window_manager
        self.total = total
        self.title = title
        self.background = bpy.app.background
        self.printing = self.background and os.environ.get(PROGRESS_VARIABLE) == "1"
        self._printed = -10  # the last percentage printed
        if not self.background:
            self.window_manager.progress_begin(0, max(total, 1))

    def step(self, index: int, name: str) -> None:
        if self.printing:
            print(f"Shading Models: {self.title} {index + 1}/{self.total} '{name}'", flush=True)
        elif not self.background:
            self.window_manager.progress_update(index)

    def fraction(self, done: float) -> None:
        """Report progress as a fraction of the whole (printed every 10 % in background mode)."""
        percent = int(done * 100)
        if self.printing:
            if percent >= self._printed + 10:
                self._printed = percent
                print(f"Shading Models: {self.title} {percent} %", flush=True)
        elif not self.background:
            self.window_manager.progress_update(done * self.total)

    def end(self) -> None:
        if not self.background:
            self.window_manager.progress_end()


def selected_meshes(operator, context) -> list:
    """The selected mesh objects; the others are named in a warning."""
    meshes, others = mesh_objects(selected_objects(context))
    if others:
        operator.report({"WARNING"}, f"Skipped objects that are not meshes: {', '.join(others)}")
    return meshes


def make_options(operator, target: Target):
    """``target``'s options from the operator's properties of the same names, or None (reported)."""
    try:
        return target.make_options(lambda name: getattr(operator, name))
    except BakeError as error:
        operator.report({"ERROR"}, str(error))
        return None


def start(operator, context, meshes: list) -> Inputs:
    """The bake's inputs (lights, camera, depsgraph), with the lighting's warnings reported."""
    inputs = gather(context, meshes)
    for message in inputs.lighting.warnings:
        operator.report({"WARNING"}, message)
    names = inputs.lighting.light_names
    if names:
        operator.report({"INFO"}, f"Lit by {plural(len(names), 'light')}: {', '.join(repr(n) for n in names)}")
    for light, objects in inputs.lighting.unlit(meshes).items():
        operator.report({"INFO"}, f"Light linking: '{light}' does not light {', '.join(repr(n) for n in objects)} (its "
                                  "receiver collection leaves them out, as in Cycles)")
    context.scene.shading_models.lights_used = ", ".join(names) or "none (ambient light only)"
    return inputs


def run_target(operator, context, target: Target, options) -> set[str]:
    """Run ``target`` on the selected meshes in object mode, with progress; report the outcome."""
    meshes = selected_meshes(operator, context)
    with object_mode(context):
        progress = Progress(context, 100, f"{target.label.lower()},")
        try:
            inputs = start(operator, context, meshes)
            results = run(target, inputs, options, progress.fraction)
        except (BakeError, OSError, ValueError) as error:
            operator.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        except Exception as error:  # keep Blender running; say what failed
            traceback.print_exc()
            operator.report({"ERROR"}, f"{target.label} failed: {type(error).__name__}: {error}")
            return {"CANCELLED"}
        finally:
            progress.end()
    return report(operator, target, results, options)


def report(operator, target: Target, results, options) -> set[str]:
    """Say what ``target``'s results hold; FINISHED when it wrote anything."""
    lines = target.reports(results, options)
    for level, message in lines:
        operator.report({level}, message)
    return {"FINISHED"} if any(level == "INFO" for level, _ in lines) else {"CANCELLED"}

