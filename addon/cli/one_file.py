"""One file: open or check the .blend, pick the scene, select the objects, run the operator, save.

A stop signal (``stop``) is looked at before the file is opened and before it is saved,
and raises only inside the operator; a save that has begun finishes.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import os
import re
import time
from collections.abc import Iterator
from pathlib import Path

import bpy

from . import manifest, stop
from .commands import Command
from .exit_codes import EXIT_FAILED, EXIT_OK, EXIT_SAVE, stop_reason
from .invocation import NOTHING_SAVED, Invocation, error
from .options import PATH_SUBTYPES, PROP_DEST

PROGRESS_VARIABLE = "SHADING_MODELS_PROGRESS"  # operators/common.py reads it


def check_open_file(invocation: Invocation) -> bool:
    """Inside Blender: the .blend given before --command must have been read from disk."""
    path = bpy.data.filepath
    if not path:
        error(invocation, f"no .blend file is open: give it before the command ({invocation.prog} COMMAND …)")
        return False
    return _is_a_file(invocation, path)


def _is_a_file(invocation: Invocation, path: str) -> bool:
    if os.path.isdir(path):
        error(invocation, f"is a folder, not a .blend file: {path}")
        return False
    if not os.path.isfile(path):  # Blender takes a missing FILE.blend for a new, unsaved file
        error(invocation, f"no such file: {path}")
        return False
    return True


def open_file(invocation: Invocation, path: str) -> bool:
    """``bin/shading-models``: open the .blend, or say why not."""
    absolute = os.path.abspath(path)
    if not _is_a_file(invocation, path):
        return False
    try:
        bpy.ops.wm.open_mainfile(filepath=absolute, load_ui=False)
    except RuntimeError as failure:
        error(invocation, f"cannot open {path}: {one_line(failure)}")
        return False
    return True


def one_line(failure: Exception) -> str:
    """Blender's report text (``Error: …`` lines, a poll message) as one line."""
    text = str(failure).strip()
    poll = re.match(r"Operator bpy\.ops\.[\w.]+\.poll\(\) (.*)", text, re.DOTALL)
    if poll:
        text = poll.group(1)
    lines = [re.sub(r"^(Error|Warning|Info): ", "", line.strip()) for line in text.splitlines() if line.strip()]
    return "; ".join(lines) or type(failure).__name__


def operator_props(args: argparse.Namespace, props: list) -> dict:
    """The operator's keyword arguments: the options given, ``{blend}`` filled into paths."""
    blend = Path(bpy.data.filepath).stem
    by_name = {p.identifier: p for p in props}
    kwargs = {}
    for dest, value in vars(args).items():
        if not dest.startswith(PROP_DEST):
            continue
        identifier = dest.removeprefix(PROP_DEST)
        prop = by_name[identifier]
        if prop.type == "STRING" and prop.subtype in PATH_SUBTYPES:
            value = value.replace("{blend}", blend)  # the operator fills {object} and {model} itself
        elif prop.type == "ENUM" and prop.is_enum_flag:
            value = set(value)
        kwargs[identifier] = value
    return kwargs


def find_scene(invocation: Invocation, command: str, name: str | None):
    """The scene named (the active one when none is), or None after saying which there are."""
    if name is None:
        return bpy.context.scene
    scene = bpy.data.scenes.get(name)
    if scene is None:
        names = ", ".join(sorted(map(repr, (s.name for s in bpy.data.scenes))))
        error(invocation, f"no scene {name!r} in {Path(bpy.data.filepath).name} (scenes: {names})", command)
    return scene


@contextlib.contextmanager
def active_scene(scene) -> Iterator[None]:
    """Work in ``scene``; the file's active scene is put back afterwards, so ``--save`` keeps it."""
    window = bpy.context.window
    if scene == bpy.context.scene:
        yield
    elif window is None:  # no window to switch: the operator sees the scene through the context
        with bpy.context.temp_override(scene=scene, view_layer=scene.view_layers[0]):
            yield
    else:
        previous = window.scene
        window.scene = scene
        try:
            yield
        finally:
            window.scene = previous


def _where() -> str:
    """``the view layer 'ViewLayer' of scene 'Scene'``, for messages."""
    return f"the view layer {bpy.context.view_layer.name!r} of scene {bpy.context.scene.name!r}"


def find_objects(invocation: Invocation, command: str, names: list[str] | None) -> list | None:
    """The objects named (all visible meshes when none are), or None after saying what is missing."""
    view_layer = bpy.context.view_layer
    if names is None:
        objects = [o for o in view_layer.objects if o.type == "MESH" and o.visible_get()]
        if not objects:
            error(invocation, f"{_where()} has no visible mesh objects", command)
        return objects or None
    missing = [n for n in names if n not in view_layer.objects]
    if missing:
        meshes = ", ".join(sorted(o.name for o in view_layer.objects if o.type == "MESH")) or "none"
        error(invocation, f"no object {', '.join(map(repr, missing))} in {_where()} (mesh objects: {meshes})", command)
        return None
    objects = [view_layer.objects[n] for n in dict.fromkeys(names)]
    others = [o for o in objects if o.type != "MESH"]
    if others:  # the operators work on meshes only: say so by name, not "select a mesh"
        said = ", ".join(f"{o.name!r} is {_a(o.type.lower())}" for o in others)
        if len(others) == len(objects):
            error(invocation, f"{said}, not a mesh", command)
            return None
        print(f"Warning: skipped objects that are not meshes: {said}", flush=True)
        objects = [o for o in objects if o.type == "MESH"]
    hidden = [o.name for o in objects if not o.visible_get()]
    if hidden:  # a hidden object is never among the selected objects the operators work on
        print(f"Warning: skipped hidden objects: {', '.join(hidden)}", flush=True)
    objects = [o for o in objects if o.visible_get()]
    if not objects:
        error(invocation, "every object given is hidden", command)
    return objects or None


def _a(noun: str) -> str:
    """``a light``, ``an empty``."""
    return f"{'an' if noun[:1] in 'aeiou' else 'a'} {noun}"


@contextlib.contextmanager
def progress_lines(wanted: bool) -> Iterator[None]:
    """The operators print their progress lines in background mode only when asked
    (``operators/common.py``: a Python script calling them gets none)."""
    previous = os.environ.get(PROGRESS_VARIABLE)
    os.environ[PROGRESS_VARIABLE] = "1" if wanted else "0"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(PROGRESS_VARIABLE, None)
        else:
            os.environ[PROGRESS_VARIABLE] = previous


@contextlib.contextmanager
def selection(objects: list) -> Iterator[None]:
    """Select exactly ``objects`` (in object mode) for the operator; put the user's selection,
    active object and mode back afterwards, so ``--save`` writes only the command's work."""
    view_layer = bpy.context.view_layer
    selected = {o.name for o in view_layer.objects if o.select_get()}
    active = view_layer.objects.active
    mode = active.mode if active is not None else "OBJECT"
    if mode != "OBJECT":  # the operators take the active edit-mode object too: leave it
        bpy.ops.object.mode_set(mode="OBJECT")
    for obj in view_layer.objects:
        obj.select_set(obj in objects)
    view_layer.objects.active = objects[0]
    try:
        yield
    finally:
        for obj in view_layer.objects:
            obj.select_set(obj.name in selected)
        view_layer.objects.active = active
        if mode != "OBJECT":
            with contextlib.suppress(RuntimeError):
                bpy.ops.object.mode_set(mode=mode)


def stopped(invocation: Invocation, command: str, when: str) -> int:
    """Say that a stop signal ended the command ``when`` (``before saving: …``); its exit code."""
    signum = stop.requested()
    error(invocation, f"stopped by {stop_reason(signum)} {when}", command)
    return stop.code(signum)


def _blend_name() -> str:
    return Path(bpy.data.filepath).name


def run_command(invocation: Invocation, command: Command, args: argparse.Namespace) -> int:
    """Run the operator on the open file, in the scene asked for, and save if asked."""
    scene = find_scene(invocation, command.name, args.scene)
    if scene is None:
        return EXIT_FAILED
    started_ns = time.time_ns()
    with active_scene(scene), progress_lines(not args.quiet):
        code, objects = _run_operator(invocation, command, args)
    if code != EXIT_OK:
        return code
    if not args.save and command.uses_objects and not _outputs(command, args, started_ns):
        # The command changed the open file only: a new user expects to find the work on disk.
        hint = "--save or --output" if "filepath" in command.renames else "--save"
        print(f"Warning: {NOTHING_SAVED} {hint}", flush=True)
    if args.save:
        if stop.requested():
            return stopped(invocation, command.name, f"before saving: {_blend_name()} is unchanged")
        code = save(invocation, command.name)
        if code == EXIT_OK and stop.requested():  # it came during the save, which finished
            _record(command, args, objects, started_ns)  # the file is done: a retry must not redo it
            return stopped(invocation, command.name, f"while saving: the save finished, {_blend_name()} is saved")
    if code == EXIT_OK:
        _record(command, args, objects, started_ns)
    return code


def _outputs(command: Command, args: argparse.Namespace, started_ns: int) -> list[str]:
    """The image files this command wrote: those matching ``--output`` (``{object}`` and
    ``{model}`` as wildcards, and the object's name the operator adds before the extension)
    written since it started."""
    kwargs = operator_props(args, command.properties() or [])
    pattern = kwargs.get("filepath")
    if not pattern:
        return []
    path = bpy.path.abspath(pattern)
    stem, ext = os.path.splitext(glob.escape(path))
    wildcard = re.sub(r"\{(object|model)\}", "*", stem) + "*" + ext
    return sorted(p for p in glob.glob(wildcard) if os.path.isfile(p) and os.stat(p).st_mtime_ns >= started_ns)


def _record(command: Command, args: argparse.Namespace, objects: list, started_ns: int) -> None:
    """In a batch worker: the manifest that says this file is done (``manifest``)."""
    run = os.environ.get(manifest.RUN_VARIABLE)
    if not run:
        return
    outputs = _outputs(command, args, started_ns)
    if not args.save and not outputs:
        return  # nothing was written: no record beside the user's file either (and nothing to skip)
    argv = getattr(args, "argv", [command.name])  # as the batch gave it, to compare with the next run's
    names = [o.name for o in objects]
    try:
        manifest.write(bpy.data.filepath, run, argv, names, outputs)
    except OSError as failure:  # the work is done all the same; a restart redoes the file
        print(f"Warning: cannot write {manifest.path_for(bpy.data.filepath)}: {failure}", flush=True)


def _run_operator(invocation: Invocation, command: Command, args: argparse.Namespace) -> tuple[int, list]:
    """The operator on the objects asked for; reports print themselves (``Info: …``, ``Warning: …``)."""
    kwargs = operator_props(args, command.properties() or [])
    objects = []
    if command.uses_objects:
        objects = find_objects(invocation, command.name, args.objects)
        if objects is None:
            return EXIT_FAILED, []
    unsaved = f": {_blend_name()} is unchanged" if args.save else ""
    with selection(objects) if objects else contextlib.nullcontext():
        if command.prepare is not None:
            command.prepare(kwargs, objects)
        try:
            with stop.raising():
                # EXEC_DEFAULT: never the modal, UI-only path of an operator's invoke().
                result = command.operator_function()("EXEC_DEFAULT", **kwargs)
        except stop.Stopped:
            return stopped(invocation, command.name, f"during {command.name}{unsaved}"), []
        except RuntimeError as failure:  # bpy.ops raises when the operator reported an error
            if stop.requested():  # the Stopped raised inside the operator, as Blender passes it on
                return stopped(invocation, command.name, f"during {command.name}{unsaved}"), []
            error(invocation, one_line(failure), command.name)
            return EXIT_FAILED, []
    if "FINISHED" not in result:
        error(invocation, f"bpy.ops.{command.operator} returned {', '.join(sorted(result))}", command.name)
        return EXIT_FAILED, []
    return EXIT_OK, objects


def save(invocation: Invocation, command: str) -> int:
    """Write the .blend back as Blender's File → Save does: beside it as ``FILE.blend@``, then
    renamed over it, the previous file kept as ``FILE.blend1``. A symbolic link stays a link:
    its target is written (and backed up beside itself), its relative paths unchanged."""
    path = bpy.data.filepath
    try:
        if os.path.islink(path):
            target = os.path.realpath(path)
            bpy.ops.wm.save_as_mainfile(filepath=target, copy=True, relative_remap=False, check_existing=False)
            print(f"Info: {Path(path).name} is a symbolic link: saved its target {target}", flush=True)
        else:
            bpy.ops.wm.save_mainfile()
    except RuntimeError as failure:
        error(invocation, f"cannot save {path}: {one_line(failure)}", command)
        return EXIT_SAVE
    return EXIT_OK
