"""Command-line use: ``blender -b FILE.blend --command shading_models COMMAND [options]``.

The same :func:`run` serves two front ends:

- Blender itself: :func:`register` adds the ``shading_models`` command
  (``bpy.utils.register_cli_command``); Blender has loaded the .blend before it calls
  :func:`main`.
- ``bin/shading-models FILE.blend COMMAND [options]``, which starts the ``bpy`` module
  from PyPI with the built extension installed and calls :func:`launch`; that opens the
  file itself.

Each subcommand wraps one operator. Its options are derived from the operator's RNA
properties, so an option added to an operator appears here without code: enums become
choices (case-insensitive), booleans ``--flag``/``--no-flag``, numbers and strings typed
arguments. ``batch`` runs one subcommand over many files in worker processes.

Exit codes (docs/batch.md): see the ``EXIT_*`` constants.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import bpy

from .surface import mesh_objects
from .targets.image import ImageOptions, image_groups, output_path

COMMAND_ID = "shading_models"  # must be a Python identifier (register_cli_command checks)

EXIT_OK = 0
EXIT_FAILED = 1  # the command failed: an operator error, an object that is not there
EXIT_USAGE = 2  # argparse's own code for a bad command line
EXIT_NO_FILE = 3  # the .blend does not exist or cannot be opened
EXIT_SAVE = 4  # --save could not write the .blend
EXIT_SETUP = 5  # bin/shading-models only: no venv Python, no built zip, install failed
EXIT_INTERRUPTED = 130  # Ctrl-C, as shells report SIGINT

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_FAILED: "the command failed (an operator error: Blender's report is printed)",
    EXIT_USAGE: "usage error (unknown option, bad value)",
    EXIT_NO_FILE: "the .blend file does not exist or cannot be opened",
    EXIT_SAVE: "--save could not write the .blend file",
    EXIT_SETUP: "bin/shading-models could not start Blender (no .venv, no built zip)",
}

# Operator properties that a command line cannot express.
_SKIPPED_TYPES = {"POINTER", "COLLECTION"}
# String subtypes that hold paths: {blend} is filled in for them.
_PATH_SUBTYPES = {"FILE_PATH", "DIR_PATH", "FILE_NAME"}
# Option destinations of operator properties carry this prefix, so that a property
# called e.g. "save" or "objects" cannot overwrite the command's own options.
_PROP_DEST = "prop_"


# --- the subcommand table ------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """One subcommand: the operator it runs and how its options differ from the operator's."""

    name: str
    operator: str  # "shading_models.bake"
    help: str
    renames: Mapping[str, str] = field(default_factory=dict)  # property → option name (without --)
    # Called with the operator's keyword arguments and the objects about to be selected,
    # just before the operator runs: the place for side work (folders to create …).
    prepare: Callable[[dict, list], None] | None = None
    notes: Mapping[str, str] = field(default_factory=dict)  # property → what the command line adds
    # Whether it works on selected objects (--objects); an image export would not.
    uses_objects: bool = True

    def operator_function(self):
        module, name = self.operator.split(".")
        return getattr(getattr(bpy.ops, module), name)

    def properties(self) -> list | None:
        """The operator's RNA properties, or None when the operator is not registered."""
        try:
            rna = self.operator_function().get_rna_type()
        except (KeyError, AttributeError, RuntimeError):
            return None
        # Hidden properties (a file browser's filter_glob …) are no user options.
        return [
            p for p in rna.properties
            if p.identifier != "rna_type" and p.type not in _SKIPPED_TYPES and not p.is_hidden
        ]


def _default(operator: str, identifier: str):
    """The default of an operator property, for options that were not given."""
    module, name = operator.split(".")
    return getattr(getattr(bpy.ops, module), name).get_rna_type().properties[identifier].default


def _prepare_bake(props: dict, objects: list) -> None:
    """Create the folders of the image files the bake will write.

    The operator refuses to save into a missing folder (right for the UI, where the
    user picks an existing one); on the command line ``--output //bakes/{object}.exr``
    should just work. The paths are computed by the add-on's own ``output_path``, so
    they are the ones the operator writes.
    """
    if props.get("target", _default("shading_models.bake", "target")) != "IMAGE" or not props.get("filepath"):
        return
    options = ImageOptions(
        model=props.get("model", _default("shading_models.bake", "model")),
        name=props.get("name", ""),
        filepath=props["filepath"],
        shared=props.get("shared", False),
    )
    meshes, _ = mesh_objects(objects)
    groups = image_groups(meshes, options)
    for _, group in groups:
        path = output_path(options, [o.name for o in group], len(groups) > 1)
        with contextlib.suppress(OSError):  # the operator then says why it cannot save
            Path(bpy.path.abspath(path)).parent.mkdir(parents=True, exist_ok=True)


def _prepare_file(props: dict, objects: list) -> None:
    """Create the folder of ``--output`` (preview and export write one file)."""
    if props.get("filepath"):
        with contextlib.suppress(OSError):  # the operator then says why it cannot save
            Path(bpy.path.abspath(props["filepath"])).parent.mkdir(parents=True, exist_ok=True)


# A new subcommand is one more entry here; a command whose operator is not registered is
# left out of the command line rather than failing it.
COMMANDS: dict[str, Command] = {
    command.name: command
    for command in (
        Command(
            "bake", "shading_models.bake",
            "bake a shading model into colour attributes or image textures",
            renames={"filepath": "output"}, prepare=_prepare_bake,
            notes={"filepath": "On the command line missing folders are created."},
        ),
        Command(
            "normals", "shading_models.recompute_normals",
            "recompute face-averaged vertex normals and store them as custom normals",
        ),
        Command(
            "preview", "shading_models.preview",
            "render the four models (and difference maps) side by side through the scene camera",
            renames={"filepath": "output"}, prepare=_prepare_file,
            notes={"filepath": "On the command line missing folders are created."},
        ),
        Command(
            "export", "shading_models.export_image",
            "write an image (a bake, the preview sheet) as EXR, PNG, TIFF or CMYK TIFF",
            renames={"filepath": "output"}, prepare=_prepare_file, uses_objects=False,
            notes={"filepath": "On the command line missing folders are created."},
        ),
    )
}


# --- how the command is called ---------------------------------------------------------------


@dataclass(frozen=True)
class Invocation:
    """What differs between ``blender --command`` and ``bin/shading-models``."""

    name: str  # prefix of messages: "shading-models: …"
    prog: str  # usage of a one-file command, before COMMAND
    batch_prog: str  # usage of batch, before its options
    # argv of a process that runs ``COMMAND [options]`` on one file; None: no batch.
    worker: Callable[[str, list[str]], list[str]] | None


def blender_invocation() -> Invocation:
    """Inside Blender (``--command``): workers are the same Blender binary."""
    binary = bpy.app.binary_path

    def worker(path: str, argv: list[str]) -> list[str]:
        return [binary, "-b", path, "--command", COMMAND_ID, *argv]

    return Invocation(
        name=COMMAND_ID,
        prog=f"blender -b FILE.blend --command {COMMAND_ID}",
        batch_prog=f"blender --command {COMMAND_ID} batch",
        worker=worker if binary else None,  # the bpy module has no binary to start
    )


def launcher_invocation(python: str, script: str) -> Invocation:
    """``bin/shading-models``: workers are the launcher again, one process per file."""
    return Invocation(
        name="shading-models",
        prog="shading-models FILE.blend",
        batch_prog="shading-models batch",
        worker=lambda path, argv: [python, script, path, *argv],
    )


def error(invocation: Invocation, message: str, command: str = "") -> None:
    """One line on stderr, in argparse's style."""
    prefix = f"{invocation.name} {command}".strip()
    print(f"{prefix}: error: {message}", file=sys.stderr, flush=True)


# --- options from RNA --------------------------------------------------------------------------


def _help_text(text: str) -> str:
    return text.replace("%", "%%")  # argparse %-formats help strings


def _enum_converter(identifiers: list[str]) -> Callable[[str], str]:
    """Case-insensitive enum names; '-' stands for '_' (``fast-phong``)."""
    by_key = {i.upper(): i for i in identifiers}

    def convert(text: str) -> str:
        return by_key.get(text.strip().upper().replace("-", "_"), text)

    return convert


def _ranged(kind: type, low, high) -> Callable[[str], int | float]:
    """``int``/``float`` that argparse rejects outside the property's hard range (Blender would clamp silently)."""

    def convert(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a{'n integer' if kind is int else ' number'}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is outside {low}–{high}")
        return value

    convert.__name__ = kind.__name__
    return convert


def _boolean(text: str) -> bool:
    """Elements of boolean arrays (single booleans use --flag/--no-flag)."""
    value = text.strip().lower()
    if value in ("1", "true", "on", "yes"):
        return True
    if value in ("0", "false", "off", "no"):
        return False
    raise argparse.ArgumentTypeError(f"{text!r} is not on/off")


def _default_text(prop) -> str:
    if prop.type == "ENUM":
        if prop.is_enum_flag:  # in the items' order; an empty set reads "none"
            value = " ".join(i.identifier for i in prop.enum_items if i.identifier in prop.default_flag) or "none"
        else:
            value = prop.default
    elif getattr(prop, "array_length", 0):
        value = " ".join(str(v) for v in prop.default_array)
    elif prop.type == "BOOLEAN":
        value = "on" if prop.default else "off"
    else:
        value = prop.default if prop.default != "" else '""'
    return f"(default: {value})"


def _option_help(prop, renamed: bool, note: str = "") -> str:
    parts = [prop.description.rstrip(".") + "." if prop.description else prop.name + "."]
    if prop.type == "ENUM":
        parts.append("; ".join(f"{item.identifier}: {item.description or item.name}" for item in prop.enum_items) + ".")
    if prop.type == "STRING" and prop.subtype in _PATH_SUBTYPES:
        parts.append("{blend} is the .blend file's name without its extension.")
    if note:
        parts.append(note)
    if renamed:
        parts.append(f"(the operator's '{prop.identifier}')")
    parts.append(_default_text(prop))
    return _help_text(" ".join(parts))


def _argument_kwargs(prop, metavar: str) -> dict:
    """argparse keyword arguments for one operator property."""
    kwargs: dict = {"default": argparse.SUPPRESS}  # only given options reach the operator
    length = getattr(prop, "array_length", 0)
    if prop.type == "ENUM":
        identifiers = [item.identifier for item in prop.enum_items]
        kwargs.update(type=_enum_converter(identifiers), choices=identifiers)
        if prop.is_enum_flag:
            kwargs["nargs"] = "*"
    elif prop.type == "BOOLEAN" and not length:
        kwargs["action"] = argparse.BooleanOptionalAction
    elif prop.type == "BOOLEAN":
        kwargs["type"] = _boolean
    elif prop.type == "INT":
        kwargs["type"] = _ranged(int, prop.hard_min, prop.hard_max)
    elif prop.type == "FLOAT":
        kwargs["type"] = _ranged(float, prop.hard_min, prop.hard_max)
    else:
        kwargs["type"] = str
    if length:
        kwargs["nargs"] = length
    if "action" not in kwargs and "choices" not in kwargs:
        kwargs["metavar"] = metavar
    return kwargs


def add_operator_options(parser: argparse.ArgumentParser, command: Command, props: list) -> None:
    """One option per operator property: ``--normal-source``, ``--float-image``/``--no-float-image`` …"""
    taken = {"objects", "save", "help"}
    group = parser.add_argument_group(f"options of bpy.ops.{command.operator}")
    for prop in props:
        option = command.renames.get(prop.identifier, prop.identifier)
        if option in taken:  # a programming error: fix it with a rename in COMMANDS
            raise ValueError(f"{command.operator}: property '{prop.identifier}' clashes with --{option}")
        taken.add(option)
        metavar = "FILE" if getattr(prop, "subtype", "") in _PATH_SUBTYPES else option.upper()
        group.add_argument(
            "--" + option.replace("_", "-"),
            dest=_PROP_DEST + prop.identifier,
            help=_option_help(prop, option != prop.identifier, command.notes.get(prop.identifier, "")),
            **_argument_kwargs(prop, metavar),
        )


# --- the parser --------------------------------------------------------------------------------


def _epilog() -> str:
    lines = ["exit codes:"] + [f"  {code}  {text}" for code, text in EXIT_CODES.items()]
    return "\n".join(lines)


def _command_parser(subparsers, invocation: Invocation, command: Command, props: list):
    parser = subparsers.add_parser(
        command.name, prog=f"{invocation.prog} {command.name}", help=command.help, description=f"{command.help[0].upper()}{command.help[1:]} "
        f"(bpy.ops.{command.operator}).", epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    if command.uses_objects:
        parser.add_argument(
            "--objects", nargs="+", metavar="NAME",
            help="objects to work on (default: every visible mesh object of the view layer)",
        )
    parser.add_argument(
        "--save", action="store_true",
        help="write the .blend back afterwards (Blender keeps the previous file as FILE.blend1); "
        "without it the .blend on disk is left untouched",
    )
    add_operator_options(parser, command, props)
    return parser


def _batch_parser(subparsers, invocation: Invocation, commands: list[str]):
    parser = subparsers.add_parser(
        "batch", prog=invocation.batch_prog, help="run one command over many .blend files in worker processes",
        usage=f"{invocation.batch_prog} [--jobs N] [--verbose] COMMAND [options] FILE.blend [FILE.blend ...]",
        description="Run COMMAND with the same options on every file, each in its own process, and end "
        "with a summary. The files are the trailing arguments ending in .blend, or everything after '--'. "
        "A failing file does not stop the others; the exit code is 1 if any failed.",
        epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--jobs", "-j", type=_ranged(int, 1, 256), default=1, metavar="N",
                        help="worker processes run at once (default: 1)")
    parser.add_argument("--verbose", "-v", action="store_true", help="print each worker's output when it ends")
    # Not dest="command": that is the top-level subcommand ("batch") itself.
    parser.add_argument("batch_command", choices=commands, metavar="COMMAND", help=", ".join(commands))
    parser.add_argument("args", nargs=argparse.REMAINDER, help="the command's options, then the files")
    return parser


def build_parser(invocation: Invocation) -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The whole command line (every registered command, and ``batch``), and each subcommand's parser."""
    parser = argparse.ArgumentParser(
        prog=invocation.prog,
        usage=f"{invocation.prog} COMMAND [options]\n       {invocation.batch_prog} [--jobs N] COMMAND [options] "
        f"FILE.blend [FILE.blend ...]\n       {invocation.prog} COMMAND --help",
        description="Shading Models from the command line: bake and recompute normals "
        "in a .blend file without the user interface. COMMAND --help lists a command's options.",
        epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    parsers = {}
    for command in COMMANDS.values():
        props = command.properties()
        if props is not None:
            parsers[command.name] = _command_parser(subparsers, invocation, command, props)
    parsers["batch"] = _batch_parser(subparsers, invocation, list(parsers))
    return parser, parsers


def parse(argv: list[str], invocation: Invocation) -> argparse.Namespace | int:
    """The parsed arguments, or the exit code when argparse stopped (0 after --help, 2 on an error)."""
    parser, parsers = build_parser(invocation)
    try:
        args, unknown = parser.parse_known_args(argv)
        if unknown:  # parse_args() would blame the top-level parser and print its usage
            parsers[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
        return args
    except SystemExit as stop:  # argparse exits; inside Blender a command must return instead
        return stop.code if isinstance(stop.code, int) else EXIT_USAGE


# --- one file ----------------------------------------------------------------------------------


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
        if not dest.startswith(_PROP_DEST):
            continue
        identifier = dest.removeprefix(_PROP_DEST)
        prop = by_name[identifier]
        if prop.type == "STRING" and prop.subtype in _PATH_SUBTYPES:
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


# --- batch -------------------------------------------------------------------------------------


@dataclass
class Outcome:
    """What one worker did."""

    path: str
    code: int
    seconds: float
    message: str
    output: str = ""

    @property
    def ok(self) -> bool:
        return self.code == EXIT_OK


_MESSAGE_WIDTH = 100  # of the summary's message column; --verbose shows whole reports


def split_files(args: list[str]) -> tuple[list[str], list[str]]:
    """(options, files): everything after ``--``, else the trailing arguments ending in .blend.

    ``--objects`` takes any number of names, so files cannot simply follow it: a name that
    ends in .blend is taken for a file.
    """
    if "--" in args:
        cut = args.index("--")
        return args[:cut], args[cut + 1:]
    cut = len(args)
    while cut > 0 and args[cut - 1].lower().endswith(".blend"):
        cut -= 1
    return args[:cut], args[cut:]


def _message(code: int, stdout: str, stderr: str, prefix: str) -> str:
    """The line that says what happened: our error line, else the last report."""
    errors = [line for line in stderr.splitlines() if line.startswith(prefix)]
    if errors:
        return errors[-1].split(": error: ", 1)[-1]
    saved = [line for line in stdout.splitlines() if line.startswith('Info: Saved "')]
    reports = [line for line in stdout.splitlines() if line.startswith(("Info: ", "Error: ")) and line not in saved]
    if code != EXIT_OK:
        lines = [line for line in stderr.splitlines() if line.strip()] or reports
        return lines[-1] if lines else f"exit code {code}"
    message = reports[-1].removeprefix("Info: ") if reports else ""
    return message + ("; saved the .blend" if saved else "")


def run_worker(invocation: Invocation, path: str, argv: list[str]) -> Outcome:
    started = time.perf_counter()
    try:
        done = subprocess.run(
            invocation.worker(path, argv), capture_output=True, text=True, errors="replace", check=False,
        )
    except OSError as failure:  # the worker could not even start
        return Outcome(path, EXIT_FAILED, time.perf_counter() - started, f"cannot start a worker: {failure}")
    seconds = time.perf_counter() - started
    message = _message(done.returncode, done.stdout, done.stderr, invocation.name)
    return Outcome(path, done.returncode, seconds, message, done.stdout + done.stderr)


def print_progress(index: int, total: int, outcome: Outcome, verbose: bool) -> None:
    status = "ok" if outcome.ok else f"FAILED (exit {outcome.code})"
    text = f"[{index}/{total}] {outcome.path}: {status}, {outcome.seconds:.1f} s"
    print(text + (f": {outcome.message}" if outcome.message and not outcome.ok else ""), flush=True)
    if verbose:
        for line in outcome.output.splitlines():
            print(f"    {line}")


def _files(count: int) -> str:
    return f"{count} file{'' if count == 1 else 's'}"


def print_summary(command: str, outcomes: list[Outcome]) -> None:
    width = max([len("file")] + [len(o.path) for o in outcomes])
    print(f"\nSummary: {command} on {_files(len(outcomes))}")
    print(f"  {'file':<{width}}  {'status':<6}  exit  {'time':>7}  message")
    for o in outcomes:
        message = o.message if len(o.message) <= _MESSAGE_WIDTH else o.message[: _MESSAGE_WIDTH - 1] + "…"
        print(f"  {o.path:<{width}}  {'ok' if o.ok else 'FAILED':<6}  {o.code:>4}  {o.seconds:>5.1f} s  {message}")
    failed = sum(not o.ok for o in outcomes)
    print(f"{len(outcomes) - failed} ok, {failed} failed", flush=True)


def run_batch(invocation: Invocation, args: argparse.Namespace) -> int:
    """Run ``args.batch_command`` on every file in ``args.jobs`` worker processes."""
    if invocation.worker is None:
        error(invocation, "batch needs a program to start per file: run it in Blender or with bin/shading-models",
              "batch")
        return EXIT_USAGE
    options, files = split_files(args.args)
    argv = [args.batch_command, *options]
    checked = parse(argv, invocation)  # a typo fails once, here, not once per file
    if not isinstance(checked, argparse.Namespace):
        return checked  # 0 after the command's --help, 2 after a bad option
    if not files:
        error(invocation, "no .blend files given (they come last, or after '--')", "batch")
        return EXIT_USAGE
    print(f"{invocation.name} batch: {args.batch_command} on {_files(len(files))}, {args.jobs} at a time", flush=True)
    outcomes: dict[int, Outcome] = {}
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:  # threads only wait for processes
        futures = {pool.submit(run_worker, invocation, path, argv): i for i, path in enumerate(files)}
        try:
            for future in as_completed(futures):
                outcomes[futures[future]] = outcome = future.result()
                print_progress(len(outcomes), len(files), outcome, args.verbose)
        except KeyboardInterrupt:  # the workers got the same SIGINT from the terminal
            pool.shutdown(wait=True, cancel_futures=True)
            error(invocation, "interrupted", "batch")
            return EXIT_INTERRUPTED
    ordered = [outcomes[i] for i in range(len(files))]
    print_summary(args.batch_command, ordered)
    failed = sum(not o.ok for o in ordered)
    if failed:
        error(invocation, f"{failed} of {len(ordered)} files failed", "batch")
        return EXIT_FAILED
    return EXIT_OK


# --- entry points ------------------------------------------------------------------------------


def run(argv: list[str], invocation: Invocation, path: str | None = None) -> int:
    """Parse ``COMMAND [options]`` (or ``batch …``) and run it.

    ``path``: the .blend to open first (bin/shading-models); None when Blender has
    already loaded it (``--command``).
    """
    args = parse(argv, invocation)
    if not isinstance(args, argparse.Namespace):
        return args
    if args.command == "batch":
        return run_batch(invocation, args)
    if path is not None and not open_file(invocation, path):
        return EXIT_NO_FILE
    if path is None and not check_open_file(invocation):
        return EXIT_NO_FILE
    return run_command(invocation, COMMANDS[args.command], args)


def _guarded(function: Callable[[], int]) -> int:
    """An unexpected exception becomes exit 1 with its traceback: Blender wants an int back."""
    try:
        return function()
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except Exception:
        traceback.print_exc()
        return EXIT_FAILED


def main(argv: list[str]) -> int:
    """``blender -b FILE.blend --command shading_models COMMAND [options]``."""
    return _guarded(lambda: run(list(argv), blender_invocation()))


def launch(argv: list[str], python: str, script: str) -> int:
    """``bin/shading-models FILE.blend COMMAND [options]``, or ``batch …``, or ``--help``."""
    invocation = launcher_invocation(python, script)

    def start() -> int:
        if not argv or argv[0].startswith("-") or argv[0] in COMMANDS or argv[0] == "batch":
            args = parse(argv, invocation)  # help, batch, or a command without its file
            if not isinstance(args, argparse.Namespace):
                return args
            if args.command == "batch":
                return run_batch(invocation, args)
            error(invocation, f"give the .blend file first: {invocation.prog} {args.command} …")
            return EXIT_USAGE
        return run(argv[1:], invocation, path=argv[0])

    return _guarded(start)


# --- registration ------------------------------------------------------------------------------

_handle = None


def register() -> None:
    global _handle
    _handle = bpy.utils.register_cli_command(COMMAND_ID, main)


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
