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
numbers and strings typed arguments. ``parser`` builds the command line, ``one_file`` runs
a command on one open .blend, ``batch`` runs one subcommand over many files in worker
processes; ``invocation`` says what differs between the two front ends.

Exit codes (docs/batch.md): see ``exit_codes``.
"""

from __future__ import annotations

import argparse
import traceback
from collections.abc import Callable

import bpy

from .batch import run_batch, split_files
from .commands import COMMANDS
from .exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_NO_FILE, EXIT_USAGE
from .invocation import COMMAND_ID, Invocation, blender_invocation, error, launcher_invocation
from .one_file import check_open_file, open_file, run_command
from .parser import parse

# The names other code uses (bin/shading-models, the root __init__, tests); the rest lives
# in the submodules.
__all__ = ["COMMANDS", "COMMAND_ID", "launch", "main", "register", "run", "split_files", "unregister"]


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
