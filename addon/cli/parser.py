"""The parser: the whole command line, one subparser per registered command, and ``batch``.

:func:`parse` needs Blender (the options come from the operators' RNA); :func:`parse_batch`
does not: the batch parent of ``bin/shading-models`` runs without it, and the workers
check the command's options.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping

from .commands import COMMANDS, Command
from .exit_codes import EXIT_CODES, EXIT_USAGE
from .invocation import Invocation
from .options import add_operator_options, ranged
from .stop import GRACE_SECONDS


def _epilog() -> str:
    lines = ["exit codes:"] + [f"  {code:>3}  {text}" for code, text in sorted(EXIT_CODES.items())]
    return "\n".join(lines)


class _Parser(argparse.ArgumentParser):
    """A usage error is three lines: the usage line, the error, where to read more; not the
    whole usage block (17 lines for bake) before a one-line error."""

    def error(self, message: str):
        usage = (self.usage or f"{self.prog} [options]").splitlines()[0].strip()
        self.exit(2, f"usage: {usage}\n{self.prog}: error: {message}\n{self.prog} --help for more\n")


def _command_parser(subparsers, invocation: Invocation, command: Command, props: list):
    parser = subparsers.add_parser(
        command.name, prog=f"{invocation.prog} {command.name}", help=command.help, description=f"{command.help[0].upper()}{command.help[1:]} "
        f"(bpy.ops.{command.operator}).", epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    if command.uses_objects:
        parser.add_argument(
            "--objects", nargs="+", action="extend", metavar="NAME",
            help="objects to work on (default: every visible mesh object of the view layer); "
            "--objects A --objects B is --objects A B",
        )
    parser.add_argument(
        "--scene", metavar="NAME",
        help="the scene to work in (default: the file's active scene, the one it was saved with); "
        "the file keeps its active scene when saved",
    )
    parser.add_argument(
        "--quiet", "-q", action="store_true",
        help="no progress lines (Shading Models: colour attribute, 50 %%); reports and errors are still printed",
    )
    parser.add_argument(
        "--save", action="store_true",
        help="write the .blend back afterwards (Blender keeps the previous file as FILE.blend1); "
        "without it the .blend on disk is left untouched",
    )
    parser.add_argument(
        "--allow-downgrade", action="store_true",
        help="with --save: save a file that a newer Blender wrote, which Blender refuses otherwise "
        "(it drops what it does not know: 'expect loss of data')",
    )
    parser.add_argument("--verbose", "-v", action="store_true", help="also Blender's own log lines (Read blend: …)")
    add_operator_options(parser, command, props)
    return parser


def batch_usage(invocation: Invocation) -> str:
    return (f"{invocation.batch_prog} [--jobs N | --scheduler tcp://HOST:PORT] [--timeout SECONDS] [--skip-done] "
            "[--json] [--verbose] COMMAND [options] FILE.blend [FILE.blend ...]")


def _batch_parser(subparsers, invocation: Invocation, commands: list[str]):
    parser = subparsers.add_parser(
        "batch", prog=invocation.batch_prog, help="run one command over many .blend files in worker processes",
        usage=batch_usage(invocation),
        description="Run COMMAND with the same options on every file, each in its own process, and end "
        "with a summary. The files are the trailing arguments ending in .blend, or everything after '--'. "
        "A file given twice (by any path or link) runs once. A failing file does not stop the others; "
        "the exit code is 1 if any failed. Ctrl-C or SIGTERM stops every worker (a save under way "
        "finishes), and the summary says what was saved, what was not and what never started.",
        epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--jobs", "-j", type=ranged(int, 1, 256), default=1, metavar="N",
                        help="worker processes run at once (default: 1)")
    parser.add_argument("--verbose", "-v", action="store_true", help="print each worker's output when it ends")
    parser.add_argument("--timeout", type=ranged(float, 1, 1e9), metavar="SECONDS",
                        help="stop a file that runs longer (SIGTERM: it stops in order, a save under way finishes; "
                        f"SIGKILL if it has not ended {GRACE_SECONDS} s later); it counts as failed")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="run the files on a Dask cluster, one task per file, instead of local workers "
                        "(docs/farm.md); --jobs is then the cluster's: its workers' threads")
    parser.add_argument("--skip-done", action="store_true",
                        help="skip files a batch already finished with the same command and options, whose "
                        ".blend and outputs have not changed since (FILE.blend.shading-models.json)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object per finished file (file, status, exit, objects, seconds, "
                        "outputs, error) instead of the progress lines and the summary table")
    # Not dest="command": that is the top-level subcommand ("batch") itself.
    parser.add_argument("batch_command", choices=commands, metavar="COMMAND", help=", ".join(commands))
    parser.add_argument("args", nargs=argparse.REMAINDER, help="the command's options, then the files")
    return parser


def _top_parser(invocation: Invocation) -> argparse.ArgumentParser:
    return _Parser(
        prog=invocation.prog,
        usage=f"{invocation.prog} COMMAND [options]\n       {batch_usage(invocation)}\n"
        f"       {invocation.prog} COMMAND --help",
        description="Shading Models from the command line, without the user interface: "
        f"{', '.join(COMMANDS)} in a .blend file, and batch over many. COMMAND --help lists a command's options.",
        epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def build_parser(invocation: Invocation, snapshot: Mapping[str, list] | None = None,
                 ) -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The whole command line (every registered command, and ``batch``), and each subcommand's
    parser; the options from the operators' RNA, or from ``snapshot`` without Blender."""
    parser = _top_parser(invocation)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    parsers = {}
    for command in COMMANDS.values():
        props = command.properties() if snapshot is None else snapshot.get(command.name)
        if props is not None:
            parsers[command.name] = _command_parser(subparsers, invocation, command, props)
    parsers["batch"] = _batch_parser(subparsers, invocation, list(parsers))
    return parser, parsers


def parse(argv: list[str], invocation: Invocation, snapshot: Mapping[str, list] | None = None,
          ) -> argparse.Namespace | int:
    """The parsed arguments, or the exit code when argparse stopped (0 after --help, 2 on an error)."""
    parser, parsers = build_parser(invocation, snapshot)
    return _parse(parser, parsers, argv)


def parse_batch(argv: list[str], invocation: Invocation) -> argparse.Namespace | int:
    """``batch …`` without Blender: the command's name is checked, its options are left to
    the workers (the first one to fail on them ends the batch with 2)."""
    parser = _top_parser(invocation)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    parsers = {"batch": _batch_parser(subparsers, invocation, list(COMMANDS))}
    return _parse(parser, parsers, argv)


# The batch's own options before COMMAND, and whether each takes a value.
_BATCH_OPTIONS = {"--jobs": True, "-j": True, "--scheduler": True, "--timeout": True, "--verbose": False, "-v": False,
                  "--skip-done": False, "--json": False, "-h": False, "--help": False}


def _misplaced_option(argv: list[str]) -> str | None:
    """A command's option given before the command in ``batch … COMMAND`` (argparse would
    take its value for the command's name: "invalid choice: '2'")."""
    if "batch" not in argv:
        return None
    rest = argv[argv.index("batch") + 1:]
    index = 0
    while index < len(rest) and rest[index].startswith("-") and rest[index] != "--":
        name = rest[index].split("=", 1)[0]
        if name not in _BATCH_OPTIONS:
            return name
        index += 2 if _BATCH_OPTIONS[name] and "=" not in rest[index] else 1
    return None


def _option_first(argv: list[str], parsers) -> str | None:
    """An option before the command (``x.blend --model flat bake``): argparse would take its
    value for the command ("invalid choice: 'flat'")."""
    if not argv or not argv[0].startswith("-") or argv[0] in ("-h", "--help"):
        return None
    command = next((word for word in argv if word in parsers and word != "batch"), None)
    return None if command is None else f"{argv[0]} comes before the command: give the command first, then its " \
        f"options ({command} {argv[0]} …)"


def _parse(parser, parsers, argv: list[str]) -> argparse.Namespace | int:
    try:
        first = _option_first(argv, parsers)
        if first is not None:
            parser.error(first)
        if "batch" in argv and argv[argv.index("batch"):].count("--") > 1:  # argparse eats the first
            parsers["batch"].error("a second '--': everything after the first '--' is a file")
        misplaced = _misplaced_option(argv)
        if misplaced is not None and "batch" in parsers:
            parsers["batch"].error(f"{misplaced} is not an option of batch: give the command's options after "
                                   f"the command (batch [--jobs N] COMMAND {misplaced} … FILE.blend …)")
        args, unknown = parser.parse_known_args(argv)
        if unknown:  # parse_args() would blame the top-level parser and print its usage
            parsers[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
        return args
    except SystemExit as stop:  # argparse exits; inside Blender a command must return instead
        return stop.code if isinstance(stop.code, int) else EXIT_USAGE
