"""One file: open or check the .blend, select the objects, run the operator, save."""

from __future__ import annotations

import argparse
import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path

import bpy

from .commands import Command
from .exit_codes import EXIT_FAILED, EXIT_OK, EXIT_SAVE
from .invocation import Invocation, error
from .options import PATH_SUBTYPES, PROP_DEST


def check_open_file(invocation: Invocation) -> bool:
    """Inside Blender: the .blend given before --command must have been read from disk."""
    path = bpy.data.filepath
    if not path:
        error(invocation, f"no .blend file is open: give it before the command ({invocation.prog} COMMAND …)")
        return False
    if not os.path.isfile(path):  # Blender takes a missing FILE.blend for a new, unsaved file
        error(invocation, f"no such file: {path}")
        return False
    return True


def open_file(invocation: Invocation, path: str) -> bool:
    """``bin/shading-models``: open the .blend, or say why not."""
    absolute = os.path.abspath(path)
    if not os.path.isfile(absolute):
        error(invocation, f"no such file: {path}")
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


def find_objects(invocation: Invocation, command: str, names: list[str] | None) -> list | None:
    """The objects named (all visible meshes when none are), or None after saying what is missing."""
    view_layer = bpy.context.view_layer
    if names is None:
        objects = [o for o in view_layer.objects if o.type == "MESH" and o.visible_get()]
        if not objects:
            error(invocation, "the view layer has no visible mesh objects", command)
        return objects or None
    missing = [n for n in names if n not in view_layer.objects]
    if missing:
        meshes = ", ".join(sorted(o.name for o in view_layer.objects if o.type == "MESH")) or "none"
        error(invocation, f"no object {', '.join(map(repr, missing))} in the view layer (mesh objects: {meshes})", command)
        return None
    objects = [view_layer.objects[n] for n in dict.fromkeys(names)]
    hidden = [o.name for o in objects if not o.visible_get()]
    if hidden:  # a hidden object is never among the selected objects the operators work on
        print(f"Warning: skipped hidden objects: {', '.join(hidden)}", flush=True)
    objects = [o for o in objects if o.visible_get()]
    if not objects:
        error(invocation, "every object given is hidden", command)
    return objects or None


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


def run_command(invocation: Invocation, command: Command, args: argparse.Namespace) -> int:
    """Run the operator on the open file; reports print themselves (``Info: …``, ``Warning: …``)."""
    kwargs = operator_props(args, command.properties() or [])
    objects = []
    if command.uses_objects:
        objects = find_objects(invocation, command.name, args.objects)
        if objects is None:
            return EXIT_FAILED
    with selection(objects) if objects else contextlib.nullcontext():
        if command.prepare is not None:
            command.prepare(kwargs, objects)
        try:
            # EXEC_DEFAULT: never the modal, UI-only path of an operator's invoke().
            result = command.operator_function()("EXEC_DEFAULT", **kwargs)
        except RuntimeError as failure:  # bpy.ops raises when the operator reported an error
            error(invocation, one_line(failure), command.name)
            return EXIT_FAILED
    if "FINISHED" not in result:
        error(invocation, f"bpy.ops.{command.operator} returned {', '.join(sorted(result))}", command.name)
        return EXIT_FAILED
    if args.save:
        return save(invocation, command.name)
    return EXIT_OK


def save(invocation: Invocation, command: str) -> int:
    """Write the .blend back as Blender's File → Save does (with its .blend1 backup)."""
    try:
        bpy.ops.wm.save_mainfile()
    except RuntimeError as failure:
        error(invocation, f"cannot save {bpy.data.filepath}: {one_line(failure)}", command)
        return EXIT_SAVE
    return EXIT_OK
