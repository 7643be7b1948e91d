"""How the command is called: ``blender --command`` or ``bin/shading-models``, and its error lines.

No bpy at import: the batch parent of ``bin/shading-models`` runs without Blender.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

COMMAND_ID = "shading_models"  # must be a Python identifier (register_cli_command checks)


@dataclass(frozen=True)
class Invocation:
    """What differs between ``blender --command`` and ``bin/shading-models``."""

    name: str  # prefix of messages: "shading-models: …"
    prog: str  # usage of a one-file command, before COMMAND
    batch_prog: str  # usage of batch, before its options
    # argv of a process that runs ``COMMAND [options]`` on one file (None: on no file, for
    # ``COMMAND --help``); None: no batch.
    worker: Callable[[str | None, list[str]], list[str]] | None
    # Variables the workers get on top of this process's environment.
    worker_environment: Mapping[str, str] = field(default_factory=dict)
    # Whether a worker lets the stop signals through itself once it can take them in order
    # (``stop.install``: ``bin/shading-models`` does): it is then started with them blocked.
    worker_unblocks_stops: bool = False


def as_argument(path: str) -> str:
    """A file name as an argument that cannot pass for an option: ``-old.blend`` → ``./-old.blend``."""
    return os.path.join(".", path) if path.startswith("-") else path


def blender_invocation() -> Invocation:
    """Inside Blender (``--command``): workers are the same Blender binary."""
    import bpy

    binary = bpy.app.binary_path

    def worker(path: str | None, argv: list[str]) -> list[str]:
        return [binary, "-b", *([as_argument(path)] if path is not None else []), "--command", COMMAND_ID, *argv]

    return Invocation(
        name=COMMAND_ID,
        prog=f"blender -b FILE.blend --command {COMMAND_ID}",
        batch_prog=f"blender --command {COMMAND_ID} batch",
        worker=worker if binary else None,  # the bpy module has no binary to start
    )


def launcher_invocation(python: str, script: str, environment: Mapping[str, str] | None = None) -> Invocation:
    """``bin/shading-models``: workers are the launcher again, one process per file."""
    return Invocation(
        name="shading-models",
        prog="shading-models FILE.blend",
        batch_prog="shading-models batch",
        worker=lambda path, argv: [python, script, *([as_argument(path)] if path is not None else []), *argv],
        worker_environment=dict(environment or {}),
        worker_unblocks_stops=True,
    )


def error(invocation: Invocation, message: str, command: str = "") -> None:
    """One line on stderr, in argparse's style."""
    prefix = f"{invocation.name} {command}".strip()
    print(f"{prefix}: error: {message}", file=sys.stderr, flush=True)
