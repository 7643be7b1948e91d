"""Command-line use: ``blender -b FILE.blend --command shading_models COMMAND [options]``.

The same :func:`run` serves two front ends:

- Blender itself: :func:`register` adds the ``shading_models`` command
  (``bpy.utils.register_cli_command``); Blender has loaded the .blend before it calls
  :func:`main`.
- ``bin/shading-models FILE.blend COMMAND [options]``, which starts the ``bpy`` module
  from PyPI with the built extension installed and calls :func:`launch`; that opens the
  file itself.

Each subcommand wraps one operator (``commands``: the table). Its options are derived from
the operator's RNA properties (``options``), so an option added to an operator appears here
without code: enums become choices (case-insensitive), booleans ``--flag``/``--no-flag``,
numbers and strings typed arguments (``snapshot`` keeps them as data in the zip, for help
without Blender). ``parser`` builds the command line, ``one_file`` runs a command on one
.blend (``saving``, ``lock``, ``written``), ``batch`` runs one subcommand over many files in
worker processes (``batch_input``, ``outcomes``, ``farm``); ``invocation`` says what differs
between the two front ends. ``stop`` stops a run in order on Ctrl-C, SIGTERM and SIGHUP;
``stdio`` keeps a closed pipe from failing one.

Only ``one_file`` (and what it calls) imports bpy, when a command runs: the batch parent,
help and usage errors of ``bin/shading-models`` (:func:`launch_without_blender`,
:func:`usage_without_blender`) run without Blender.

Exit codes (docs/batch.md): see ``exit_codes``.
"""

from __future__ import annotations

import argparse
import os
import traceback
from collections.abc import Callable, Mapping

from . import stop
from .batch import run_batch
from .batch_input import split_files
from .commands import COMMANDS
from .exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, stop_reason
from .invocation import COMMAND_ID, Invocation, blender_invocation, error, launcher_invocation
from .parser import parse, parse_batch
from .stdio import closed_pipes_tolerated, tolerate_closed_pipes

# The names other code uses (bin/shading-models, the root __init__, tests); the rest lives
# in the submodules. Importing this package does not import bpy (the batch parent of
# bin/shading-models runs without Blender); what runs a command imports it when it runs.
__all__ = [
    "COMMANDS", "COMMAND_ID", "launch", "launch_without_blender", "main", "register", "run", "split_files",
    "starts_with_a_file", "stopped_by", "unregister", "usage_without_blender",
]


def run(argv: list[str], invocation: Invocation, path: str | None = None) -> int:
    """Parse ``COMMAND [options]`` (or ``batch …``) and run it.

    ``path``: the .blend to open first (bin/shading-models); None when Blender has
    already loaded it (``--command``).
    """
    from .one_file import long_paths, operator_props, run_on_file, stopped

    args = parse(argv, invocation)
    if not isinstance(args, argparse.Namespace):
        return args
    if args.command == "batch":
        return run_batch(invocation, args)
    args.argv = list(argv)  # COMMAND [options]: what the batch's manifest records (manifest.py)
    command = COMMANDS[args.command]
    props = command.properties() or []
    kwargs = operator_props(args, props)
    # Options that do not go together, paths Blender would cut short: before anything is opened.
    problem = (command.check(kwargs, command) if command.check else None) or long_paths(kwargs, props, path or "")
    if problem:
        error(invocation, problem, args.command)
        return EXIT_USAGE
    if stop.requested():  # a signal while Blender started: nothing is opened
        return stopped(invocation, args.command, f"before {path or 'the file'} was opened: nothing was done")
    return run_on_file(invocation, command, args, path)


def _guarded(function: Callable[[], int]) -> int:
    """An unexpected exception becomes exit 1 with its traceback: Blender wants an int back."""
    try:
        return function()
    except stop.Stopped as stopped:  # a stop outside the places that handle it
        return stop.code(stopped.signum)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except Exception:
        traceback.print_exc()
        return EXIT_FAILED


def main(argv: list[str]) -> int:
    """``blender -b FILE.blend --command shading_models COMMAND [options]``."""
    with closed_pipes_tolerated():
        return _guarded(lambda: run(list(argv), blender_invocation()))


def starts_with_a_file(argv: list[str]) -> bool:
    """``FILE.blend COMMAND …`` (a name like ``-old.blend`` too, when it is a file), not
    ``batch …``, ``--help`` or ``COMMAND …``: only a file's command needs Blender."""
    if not argv or argv[0] == "batch" or argv[0] in COMMANDS:
        return False
    return not argv[0].startswith("-") or (argv[0].lower().endswith(".blend") and os.path.isfile(argv[0]))


def _without_a_file(argv: list[str], invocation: Invocation, snapshot=None) -> int:
    """Help, batch, or a command given without its file (said)."""
    given = [a for a in argv[1:] if a.lower().endswith(".blend")]
    if argv and argv[0] in COMMANDS and given and not set(argv) & {"-h", "--help"}:  # bake scene.blend
        error(invocation, f"give the .blend file first: {invocation.prog.split()[0]} {given[0]} {argv[0]} …")
        return EXIT_USAGE
    args = parse(argv, invocation, snapshot)  # help, batch, or a command without its file
    if not isinstance(args, argparse.Namespace):
        return args
    if args.command == "batch":
        return run_batch(invocation, args)
    error(invocation, f"give the .blend file first: {invocation.prog} {args.command} …")
    return EXIT_USAGE


def launch(argv: list[str], python: str, script: str) -> int:
    """``bin/shading-models FILE.blend COMMAND [options]``, or ``--help``; Blender has started
    with the stop signals held back (``stop.block``): they are let through now."""
    stop.install()
    tolerate_closed_pipes()
    invocation = launcher_invocation(python, script)

    def start() -> int:
        if not starts_with_a_file(argv):
            return _without_a_file(argv, invocation)
        return run(argv[1:], invocation, path=argv[0])

    code = _guarded(start)
    if code == EXIT_OK and stop.requested():  # bin/shading-models ends by it all the same
        error(invocation, f"stopped by {stop_reason(stop.requested())} after the command had finished: its work is kept")
    return code


def launch_without_blender(argv: list[str], python: str, script: str, environment: Mapping[str, str]) -> int | None:
    """``bin/shading-models batch …``, ``--help``, ``COMMAND --help`` without Blender in this
    process: a batch only starts workers (``environment``: the variables they get, the copy
    of the zip they install); help is built from the zip's snapshot of the options
    (``snapshot``). None when there is no snapshot and Blender must start for the options."""
    from . import snapshot

    options = None
    if argv[:1] != ["batch"]:
        options = snapshot.load()
        if options is None:
            return None
    stop.install()
    tolerate_closed_pipes()
    invocation = launcher_invocation(python, script, environment)
    if argv[:1] == ["batch"]:
        return _guarded(lambda: _batch(argv, invocation))
    return _guarded(lambda: _without_a_file(argv, invocation, options))


def usage_without_blender(argv: list[str], python: str, script: str) -> int | None:
    """``bin/shading-models FILE.blend COMMAND [options]`` parsed before Blender starts (from the
    zip's snapshot): a usage error or ``--help`` is answered at once (its exit code), else
    None and the command runs (its options are parsed again, from the operators' RNA)."""
    from . import snapshot

    options = snapshot.load()
    if options is None:
        return None
    args = parse(argv[1:], launcher_invocation(python, script), options)
    return args if isinstance(args, int) else None


def _batch(argv: list[str], invocation: Invocation) -> int:
    args = parse_batch(argv, invocation)
    if not isinstance(args, argparse.Namespace):
        return args
    return run_batch(invocation, args)


def stopped_by() -> int | None:
    """The stop signal this process received (bin/shading-models ends by it), else None."""
    return stop.requested()


# --- registration ------------------------------------------------------------------------------

_handle = None


def register() -> None:
    import bpy

    global _handle
    _handle = bpy.utils.register_cli_command(COMMAND_ID, main)


def unregister() -> None:
    import bpy

    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
