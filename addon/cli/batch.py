"""Batch: one subcommand over many .blend files, each in its own worker process, and a summary."""

from __future__ import annotations

import argparse
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

from .exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from .invocation import Invocation, error
from .parser import parse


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
