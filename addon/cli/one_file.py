"""One file: open or check the .blend, pick the scene, select the objects, run the operator, save.

- A run that saves, or writes a batch's manifest, holds the file (``lock``) from before it
  reads it until after it has saved it: two runs on one file take turns.
- The file is opened with its UI, so that ``--save`` (``saving``) writes back what File →
  Save keeps; Blender's log lines are left out unless ``--verbose`` (``blender_lines``).
- A file from a newer Blender is said, and not saved unless ``--allow-downgrade``.
- A stop signal (``stop``) is looked at before the file is opened and before it is saved,
  and raises only inside the operator; a save that has begun finishes.
- In a batch worker, a finished file gets its record (``manifest``): what it read and
  wrote (``written``), by content.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path

import bpy

from ..blender.paths import safe_part
from . import lock, manifest, stop
from .blender_lines import LOG_LINE, sifted
from .commands import Command
from .exit_codes import EXIT_FAILED, EXIT_NO_FILE, EXIT_OK, EXIT_SAVE, stop_reason
from .invocation import Invocation, error
from .options import PATH_SUBTYPES, PROP_DEST
from .outcomes import NEWER_FILE, NO_MANIFEST, NOTHING_SAVED
from .saving import file_size_limit, save
from .written import Outputs

PROGRESS_VARIABLE = "SHADING_MODELS_PROGRESS"  # operators/common.py reads it
# Blender's paths (FILE_MAX, 1024 bytes with the terminating NUL): a longer one is cut short.
MAX_PATH_BYTES = 1023


def check_open_file(invocation: Invocation, command: str) -> bool:
    """Inside Blender: the .blend given before --command must have been read from disk."""
    path = bpy.data.filepath
    if not path:
        error(invocation, f"no .blend file is open: give it before the command ({invocation.prog} COMMAND …)",
              command)
        return False
    return _is_a_file(invocation, path, command)


def too_long(path: str) -> str | None:
    """Why Blender would cut ``path`` short (its absolute form over :data:`MAX_PATH_BYTES`), else None."""
    size = len(os.fsencode(os.path.abspath(path)))
    if size <= MAX_PATH_BYTES:
        return None
    return f"is {size} bytes long as an absolute path, more than Blender's {MAX_PATH_BYTES}"


def _is_a_file(invocation: Invocation, path: str, command: str) -> bool:
    long = too_long(path)
    if long:  # Blender would open (or save) a path cut short: another file, or none
        error(invocation, f"{path[:60]}…{path[-30:]} {long}: move it to a shorter path or link it from one", command)
        return False
    if os.path.isdir(path):
        error(invocation, f"is a folder, not a .blend file: {path}", command)
        return False
    if not os.path.isfile(path):  # Blender takes a missing FILE.blend for a new, unsaved file
        error(invocation, f"no such file: {path}", command)
        return False
    return True


def open_file(invocation: Invocation, path: str, verbose: bool, command: str) -> bool:
    """``bin/shading-models``: open the .blend with its UI (its workspaces, screens and
    editors, which ``--save`` writes back as File → Save does), or say why not. Blender's
    log lines ("Read blend: …") only with ``verbose``."""
    try:
        with sifted(lambda line: verbose or not LOG_LINE.match(line)):
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=True)
    except RuntimeError as failure:
        error(invocation, f"cannot open {path}: {one_line(failure)}", command)
        return False
    return True


def long_paths(kwargs: dict, props: list, blend: str) -> str | None:
    """A path option that Blender would cut short (its absolute form over MAX_PATH_BYTES):
    the image a bake saves keeps its path in the .blend, where it is cut at 1024 bytes."""
    by_name = {p.identifier: p for p in props}
    blend = blend or bpy.data.filepath
    for name, value in kwargs.items():
        prop = by_name.get(name)
        if prop is None or prop.type != "STRING" or prop.subtype not in PATH_SUBTYPES or not value:
            continue
        absolute = os.path.join(os.path.dirname(os.path.abspath(blend)), value[2:]) if value.startswith("//") else value
        long = too_long(absolute)
        if long:
            return f"{value[:40]}…{value[-20:]} {long}: choose a shorter path"
    return None


def newer_file(invocation: Invocation, command: str, args: argparse.Namespace) -> int | None:
    """A file saved by a newer Blender: said always (Blender drops what it does not know);
    with ``--save`` refused unless ``--allow-downgrade`` (EXIT_SAVE), before anything is done."""
    written, here = tuple(bpy.data.version), tuple(bpy.app.version_file)
    if written <= here:
        return None
    version = ".".join(map(str, written[:2]))
    print(f"Warning: {_blend_name()} {NEWER_FILE} ({version}) than this one ({bpy.app.version_string}): "
          "Blender reads what it knows of it and drops the rest", flush=True)
    if args.save and not args.allow_downgrade:
        error(invocation, f"refusing to --save {_blend_name()}: Blender {version} wrote it, and this Blender "
              f"({bpy.app.version_string}) would drop what it does not know; bake it with Blender {version} or "
              "newer, or add --allow-downgrade to save it anyway", command)
        return EXIT_SAVE
    return None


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
    # Made safe as the operators make {object} (a name with a newline, a ':' … is no file name).
    blend = safe_part(Path(bpy.data.filepath).stem)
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


def _batch_run() -> str | None:
    """The batch run this process works for (``manifest.RUN_VARIABLE``), else None."""
    return os.environ.get(manifest.RUN_VARIABLE) or None


def _say_waiting(path: str) -> None:
    print(f"Info: waiting for {Path(path).name}: another run holds it (it is baking and saving it); "
          "this one goes on when that one ends", flush=True)


def run_on_file(invocation: Invocation, command: Command, args: argparse.Namespace, path: str | None) -> int:
    """Open the .blend at ``path`` (None: Blender opened it already, ``--command``), run the
    command on it and save if asked. A run that saves, or writes a batch's manifest, holds
    the file (``lock``) from before it is read until after it is saved."""
    if path is None and not check_open_file(invocation, command.name):
        return EXIT_NO_FILE
    if path is not None and not _is_a_file(invocation, path, command.name):
        return EXIT_NO_FILE
    blend = path if path is not None else bpy.data.filepath
    run = _batch_run()
    waited = []

    def waiting() -> None:
        waited.append(True)
        _say_waiting(blend)

    try:
        with lock.holding(blend, waiting) if args.save or run else contextlib.nullcontext(lock.Hold(None)) as hold:
            if stop.requested():  # a signal while Blender started, or while this run waited
                return stopped(invocation, command.name, f"before {path or 'the file'} was opened: nothing was done")
            if run and _finished_by_an_earlier_attempt(blend, args.argv, run):
                return EXIT_OK
            if waited and os.environ.get(manifest.SKIP_VARIABLE) and manifest.why_not_done(blend, args.argv) is None:
                print("Info: done already: another batch finished it while this one waited for it", flush=True)
                return EXIT_OK
            before = manifest.digest(blend) if run else None  # the file as it is read (it is held)
            if path is not None and not open_file(invocation, path, args.verbose, command.name):
                return EXIT_NO_FILE
            code = newer_file(invocation, command.name, args)
            if code is not None:
                return code
            return run_command(invocation, command, args, hold, before)
    except lock.Stopped:
        return stopped(invocation, command.name, f"while waiting for {path or 'the file'}: nothing was done")


def _finished_by_an_earlier_attempt(blend: str, argv: list[str], run: str) -> bool:
    """A retried farm task: the attempt whose worker died finished the file (its record is of
    this run, and the file is as it left it), so it is not baked a second time."""
    record = manifest.find(blend, argv, run)
    if record is None or manifest.digest(blend) != record["after"]:
        return False
    print("Info: finished by an earlier attempt of this batch (its worker died): not redone", flush=True)
    return True


def run_command(invocation: Invocation, command: Command, args: argparse.Namespace, hold: lock.Hold | None = None,
                before: list | None = None) -> int:
    """Run the operator on the open file, in the scene asked for, and save if asked."""
    scene = find_scene(invocation, command.name, args.scene)
    if scene is None:
        return EXIT_FAILED
    with active_scene(scene), progress_lines(not args.quiet):
        code, objects, outputs = _run_operator(invocation, command, args)
    if code != EXIT_OK:
        return code
    written = outputs.written()
    if not args.save and command.uses_objects and not written:
        # The command changed the open file only: a new user expects to find the work on disk.
        hint = "--save or --output" if "filepath" in command.renames else "--save"
        print(f"Warning: {NOTHING_SAVED} {hint}", flush=True)
    if args.save:
        if stop.requested():
            return stopped(invocation, command.name, f"before saving: {_blend_name()} is unchanged")
        code = save(invocation, command.name, hold)
        if code == EXIT_OK and stop.requested():  # it came during the save, which finished
            _record(command, args, objects, written, before)  # the file is done: a retry must not redo it
            return stopped(invocation, command.name, f"while saving: the save finished, {_blend_name()} is saved")
    if code == EXIT_OK:
        _record(command, args, objects, written, before)
    return code


def _record(command: Command, args: argparse.Namespace, objects: list, written: list[str], before: list | None) -> None:
    """In a batch worker: the manifest that says this file is done (``manifest``)."""
    run = _batch_run()
    if not run or before is None or (not args.save and not written):
        return  # nothing was written: no record beside the user's file either (and nothing to skip)
    blend = bpy.data.filepath
    after = manifest.digest(blend) if args.save else before
    try:
        manifest.write(blend, run, args.argv, [o.name for o in objects], before, after or before,
                       _inputs(command.reads_images), written)
    except OSError as failure:  # the work is done all the same; a restart redoes the file
        print(f"Warning: {NO_MANIFEST} ({Path(manifest.path_for(blend)).name}: {failure.strerror or failure}): "
              "--skip-done will run the file again", flush=True)


def _inputs(images: bool) -> dict[str, list | None]:
    """The files the .blend reads, by content (None: missing): its linked libraries and, with
    ``images``, its images' files (each UDIM tile's). A changed texture makes --skip-done
    bake again."""
    found: dict[str, list | None] = {}
    for library in bpy.data.libraries:
        found[os.path.abspath(bpy.path.abspath(library.filepath, library=library.parent))] = None
    for image in bpy.data.images if images else ():
        if image.source not in ("FILE", "TILED", "SEQUENCE", "MOVIE") or image.packed_file is not None:
            continue
        if not image.filepath_raw or (image.source == "TILED" and len(image.packed_files)):
            continue
        path = bpy.path.abspath(image.filepath_raw, library=image.library)
        tiles = [t.number for t in image.tiles] if image.source == "TILED" else [None]
        for number in tiles:
            tile = path if number is None else path.replace("<UDIM>", str(number))
            found[os.path.abspath(tile)] = None
    return {path: manifest.digest(path) for path in found}


def _run_operator(invocation: Invocation, command: Command, args: argparse.Namespace) -> tuple[int, list, Outputs]:
    """The operator on the objects asked for; reports print themselves (``Info: …``, ``Warning: …``).
    Returns the exit code, the objects and what ``--output`` named before it ran."""
    kwargs = operator_props(args, command.properties() or [])
    objects = []
    if command.uses_objects:
        objects = find_objects(invocation, command.name, args.objects)
        if objects is None:
            return EXIT_FAILED, [], Outputs(None, None, None)
    outputs = _expected_outputs(command, kwargs, objects)
    unsaved = f": {_blend_name()} is unchanged" if args.save else ""
    _fit_threads(kwargs)
    with selection(objects) if objects else contextlib.nullcontext():
        if command.prepare is not None:
            command.prepare(kwargs, objects)
        try:
            with stop.raising():
                # EXEC_DEFAULT: never the modal, UI-only path of an operator's invoke().
                result = command.operator_function()("EXEC_DEFAULT", **kwargs)
        except stop.Stopped:
            return stopped(invocation, command.name, f"during {command.name}{unsaved}"), [], outputs
        except RuntimeError as failure:  # bpy.ops raises when the operator reported an error
            if stop.requested():  # the Stopped raised inside the operator, as Blender passes it on
                return stopped(invocation, command.name, f"during {command.name}{unsaved}"), [], outputs
            message = one_line(failure)
            limit = file_size_limit()
            if limit is not None and "cannot write" in message.lower():  # OpenImageIO's own words do not say why
                message += f" (this process may write files of at most {limit:,} bytes: ulimit -f)"
            error(invocation, message, command.name)
            return EXIT_FAILED, [], outputs
    if "FINISHED" not in result:
        error(invocation, f"bpy.ops.{command.operator} returned {', '.join(sorted(result))}", command.name)
        return EXIT_FAILED, [], outputs
    return EXIT_OK, objects, outputs


def _expected_outputs(command: Command, kwargs: dict, objects: list) -> Outputs:
    """What ``--output`` names, before the operator writes it (``written``)."""
    pattern = kwargs.get("filepath")
    if not pattern:
        return Outputs(None, None, None)
    template = os.path.abspath(bpy.path.abspath(pattern))
    if not command.outputs_by_object:
        return Outputs(template, None, None)
    model = kwargs.get("model") or command.operator_function().get_rna_type().properties["model"].default
    return Outputs(template, [o.name for o in objects], model.lower())


def _fit_threads(kwargs: dict) -> None:
    """More threads than cores only costs memory (the bake is the same on any count), and
    the memory check then blames the bake's size: baked on every core instead, saying so."""
    cores = os.cpu_count() or 1
    if kwargs.get("threads", 0) > cores:
        print(f"Warning: --threads {kwargs['threads']} is more than the {cores} cores here: the bake uses {cores} "
              "(the result is the same on any number)", flush=True)
        kwargs["threads"] = cores
