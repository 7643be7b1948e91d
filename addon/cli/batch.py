"""Batch: one subcommand over many .blend files, each in its own worker process, and a summary.

No bpy here: ``bin/shading-models batch`` runs this without Blender (only the workers start
it), and inside Blender it is the same code.

- The files are resolved first: the same file given twice (by another path, ``./``, a
  symbolic or hard link: the same inode) runs once, and a line says so. Two workers
  saving one file would rotate each other's save into the backup.
- The workers are started from this thread, each in its own process group (a Ctrl-C in
  the terminal reaches this process only) with its stdin closed.
- A stop signal (Ctrl-C, SIGTERM, SIGHUP) is passed on to every worker under way, once;
  no new one starts. Each stops as ``stop.py`` says (a save that has begun finishes); this
  process waits for them all, prints the summary (what was saved, what stopped unsaved,
  what never started) and ends by the same signal. ``bin/shading-models`` workers are
  also sent SIGTERM by the kernel when this process dies, even by SIGKILL (Linux).
- The command's options are checked by the workers: the first that exits with 2 (a
  usage error) ends the batch with 2 and its message, and no new worker starts.
- Each worker is given the batch's run id (``manifest.RUN_VARIABLE``): a file it finishes
  gets its manifest, which ``--skip-done`` reads on the next run.
- ``--scheduler`` hands the same per-file commands to a Dask cluster instead (``farm``,
  imported only then); the progress lines, summary and exit codes are these.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import subprocess
import sys
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass, field

from . import manifest, stop
from .exit_codes import EXIT_FAILED, EXIT_OK, EXIT_SCHEDULER, EXIT_USAGE, STOP_SIGNALS, describe, stop_reason
from .invocation import NOTHING_SAVED, Invocation, error

# Read by bin/shading-models in a worker (its copy of the name is there): the parent's pid,
# to be stopped when the parent dies.
PARENT_VARIABLE = "SHADING_MODELS_BATCH_PARENT"
_SAVED = re.compile(r'^Info: Saved (copy as )?"', re.MULTILINE)  # Blender's report of a save
_MESSAGE_WIDTH = 100  # of the summary's message column; --verbose shows whole reports
_HELP = ("-h", "--help")


@dataclass
class Outcome:
    """What one worker did; ``code`` None: it never started."""

    path: str
    code: int | None
    seconds: float
    message: str
    output: str = ""
    saved: bool = False
    objects: list[str] = field(default_factory=list)  # from the file's manifest, when it finished
    outputs: list[str] = field(default_factory=list)
    skipped: bool = False  # --skip-done: finished by an earlier batch

    @property
    def ok(self) -> bool:
        return self.code == EXIT_OK

    @property
    def stopped(self) -> bool:
        return self.code is not None and (-self.code in STOP_SIGNALS or self.code - 128 in STOP_SIGNALS)

    @property
    def status(self) -> str:
        if self.code is None:
            return "not run"
        if self.skipped:
            return "skipped"
        return "ok" if self.ok else "stopped" if self.stopped else "FAILED"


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


def _identity(path: str) -> tuple:
    """The same for two paths of one file: its device and inode, else (missing) its resolved path."""
    try:
        status = os.stat(path)  # follows symbolic links
    except OSError:
        return ("path", os.path.normcase(os.path.realpath(path)))
    return ("inode", status.st_dev, status.st_ino)


def unique_files(files: list[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """(each file once, in the order given; (duplicate, the path it repeats) pairs)."""
    first: dict[tuple, str] = {}
    duplicates = []
    for path in files:
        seen = first.setdefault(_identity(path), path)
        if seen is not path:
            duplicates.append((path, seen))
    return list(first.values()), duplicates


def _message(code: int, stdout: str, stderr: str, prefix: str) -> str:
    """The line that says what happened: our error line, else the last report."""
    errors = [line for line in stderr.splitlines() if line.startswith(prefix)]
    if errors:
        return errors[-1].split(": error: ", 1)[-1]
    saved = [line for line in stdout.splitlines() if _SAVED.match(line)]
    reports = [line for line in stdout.splitlines() if line.startswith(("Info: ", "Error: ")) and line not in saved]
    if code < 0:  # ended by a signal without saying why: the signal says it
        return describe(code)
    if code != EXIT_OK:
        lines = [line for line in stderr.splitlines() if line.strip()] or reports
        return lines[-1] if lines else describe(code)
    message = reports[-1].removeprefix("Info: ") if reports else ""
    hint = next((line.removeprefix("Warning: ") for line in stdout.splitlines() if NOTHING_SAVED in line), "")
    if hint:  # the worker's hint, which the summary would otherwise drop
        message += f"; {hint}"
    return message + ("; saved the .blend" if saved else "")


class _Worker:
    """One worker process, started from this thread; a thread collects its output."""

    def __init__(self, invocation: Invocation, path: str, argv: list[str], done: queue.Queue, run: str):
        self.path = path
        self.invocation = invocation
        self.started = time.perf_counter()
        self.signalled = False
        self.outcome: Outcome | None = None
        self.run = run
        environment = {**os.environ, **invocation.worker_environment, PARENT_VARIABLE: str(os.getpid()),
                       manifest.RUN_VARIABLE: run}
        try:
            self.process = subprocess.Popen(
                invocation.worker(path, argv), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True, errors="replace", env=environment, process_group=0,
            )
        except OSError as failure:  # the worker could not even start
            self.process = None
            self.outcome = Outcome(path, EXIT_FAILED, 0.0, f"cannot start a worker: {failure}")
            done.put(self)
            return
        threading.Thread(target=self._collect, args=(done,), daemon=True).start()

    def _collect(self, done: queue.Queue) -> None:
        out, err = self.process.communicate()
        code = self.process.returncode
        message = _message(code, out, err, self.invocation.name)
        seconds = time.perf_counter() - self.started
        outcome = Outcome(self.path, code, seconds, message, out + err, bool(_SAVED.search(out)))
        self.outcome = with_record(outcome, run=self.run)
        done.put(self)

    def stop(self, signum: int) -> None:
        """Pass the stop signal on, once (a second would only be noted by the worker)."""
        if self.process is not None and not self.signalled:
            self.signalled = True
            self.process.send_signal(signum)  # does nothing once the worker has been waited for


def with_record(outcome: Outcome, record: dict | None = None, run: str | None = None) -> Outcome:
    """A finished file's objects and outputs, from its manifest: ``record``, else the one
    batch ``run`` wrote (not an older run's, should this one's not have been written), else
    whichever is there (a skipped file's)."""
    if outcome.ok:
        if record is None:
            record = manifest.done_in_run(outcome.path, run) if run else manifest.read(outcome.path)
        record = record or {}
        outcome.objects = list(record.get("objects", []))
        outcome.outputs = list(record.get("outputs", {}))
        if outcome.saved:
            outcome.outputs.insert(0, os.path.abspath(outcome.path))
    return outcome


def as_json(outcome: Outcome) -> str:
    """The ``--json`` line of one finished file."""
    return json.dumps({
        "file": outcome.path, "status": outcome.status.lower(), "exit": outcome.code,
        "objects": outcome.objects, "seconds": round(outcome.seconds, 3), "outputs": outcome.outputs,
        "error": None if outcome.ok else outcome.message,
    })


def _files(count: int) -> str:
    return f"{count} file{'' if count == 1 else 's'}"


def print_progress(index: int, total: int, outcome: Outcome, verbose: bool, as_lines: bool = False) -> None:
    """One line per finished file: ``[2/5] a.blend: ok, 2.0 s``, or its JSON object (``--json``)."""
    if as_lines:
        print(as_json(outcome), flush=True)
        return
    if outcome.skipped:
        print(f"[{index}/{total}] {outcome.path}: skipped: {outcome.message}", flush=True)
        return
    status = "ok" if outcome.ok else outcome.status if outcome.stopped else f"FAILED ({describe(outcome.code)})"
    text = f"[{index}/{total}] {outcome.path}: {status}, {outcome.seconds:.1f} s"
    print(text + (f": {outcome.message}" if outcome.message and not outcome.ok else ""), flush=True)
    if verbose:
        for line in outcome.output.splitlines():
            print(f"    {line}")


def print_summary(command: str, outcomes: list[Outcome], saving: bool) -> None:
    width = max([len("file")] + [len(o.path) for o in outcomes])
    print(f"\nSummary: {command} on {_files(len(outcomes))}")
    print(f"  {'file':<{width}}  {'status':<7}  exit  {'saved  ' if saving else ''}{'time':>7}  message")
    for o in outcomes:
        message = o.message if len(o.message) <= _MESSAGE_WIDTH else o.message[: _MESSAGE_WIDTH - 1] + "…"
        code = "-" if o.code is None else str(o.code)
        saved = f"{'yes' if o.saved else 'no':<5}  " if saving else ""
        time_text = "-" if o.code is None else f"{o.seconds:.1f} s"
        print(f"  {o.path:<{width}}  {o.status:<7}  {code:>4}  {saved}{time_text:>7}  {message}")
    statuses = ("ok", "skipped", "FAILED", "stopped", "not run")
    counts = {status: sum(o.status == status for o in outcomes) for status in statuses}
    tally = ", ".join(f"{n} {'failed' if status == 'FAILED' else status}" for status, n in counts.items()
                      if n or status in ("ok", "FAILED"))
    if saving:
        tally += f"; {sum(o.saved for o in outcomes)} saved"
    print(tally, flush=True)


def _run_workers(invocation: Invocation, files: list[str], argv: list[str], args: argparse.Namespace, run: str,
                 first: int) -> list[Outcome]:
    """Every file through a worker, ``args.jobs`` at a time, until done or stopped; ``first``
    files were already reported (skipped)."""
    jobs = min(args.jobs, max(len(files), 1))
    total = first + len(files)
    pending = deque(files)
    running: dict[str, _Worker] = {}
    done: queue.Queue[_Worker] = queue.Queue()
    outcomes: dict[str, Outcome] = {}
    announced = usage_failed = False

    def pass_on(signum: int) -> None:  # in the signal handler: no printing here
        for worker in list(running.values()):
            worker.stop(signum)

    with stop.listening(pass_on):
        while pending or running:
            while pending and len(running) < jobs and stop.requested() is None and not usage_failed:
                worker = _Worker(invocation, pending.popleft(), argv, done, run)
                running[worker.path] = worker
                if stop.requested() is not None:  # came while it started: it gets it too
                    worker.stop(stop.requested())
            signum = stop.requested()
            if not running:  # stopped, or the options were wrong: the rest never start
                break
            if signum is not None and not announced:
                announced = True
                error(invocation, f"stopping ({stop_reason(signum)}): waiting for {_files(len(running))} under way "
                      f"(a save that has begun finishes); {_files(len(pending))} not started", "batch")
            try:
                worker = done.get(timeout=0.25)  # the wait is cut short by a signal's handler
            except queue.Empty:
                continue
            del running[worker.path]
            outcomes[worker.path] = outcome = worker.outcome
            if outcome.code == EXIT_USAGE:  # said once, at the end
                usage_failed = True
            else:
                print_progress(first + len(outcomes), total, outcome, args.verbose, args.json)
    for path in pending:
        outcomes[path] = Outcome(path, None, 0.0, "never started")
    return [outcomes[path] for path in files]


def _skip_done(files: list[str], argv: list[str]) -> list[Outcome]:
    """``--skip-done``: the files a batch already finished with ``argv``, unchanged since."""
    skipped = []
    for path in files:
        if manifest.is_done(path, argv):
            outcome = Outcome(path, EXIT_OK, 0.0, f"done already (same options; {manifest.path_for(path)})",
                              skipped=True)
            skipped.append(with_record(outcome))
    return skipped


def run_batch(invocation: Invocation, args: argparse.Namespace) -> int:
    """Run ``args.batch_command`` on every file in ``args.jobs`` worker processes, or as one
    task per file on the Dask cluster at ``args.scheduler``."""
    if invocation.worker is None:
        error(invocation, "batch needs a program to start per file: run it in Blender or with bin/shading-models",
              "batch")
        return EXIT_USAGE
    options, given = split_files(args.args)
    argv = [args.batch_command, *options]
    if any(option in _HELP for option in options):  # the command's own help, from a worker
        return subprocess.run(invocation.worker(None, [args.batch_command, "--help"]), check=False).returncode
    if not given:
        error(invocation, "no .blend files given (they come last, or after '--')", "batch")
        return EXIT_USAGE
    files, duplicates = unique_files(given)
    for duplicate, first in duplicates:
        print(f"{invocation.name} batch: {duplicate} is the same file as {first}: it runs once", flush=True)
    skipped = _skip_done(files, argv) if args.skip_done else []
    to_run = [path for path in files if path not in {o.path for o in skipped}]
    for index, outcome in enumerate(skipped, 1):
        print_progress(index, len(files), outcome, args.verbose, args.json)
    run = uuid.uuid4().hex  # the manifests this batch writes say so (a retried farm task reads it)
    heading = sys.stderr if args.json else sys.stdout  # --json: stdout holds JSON lines only
    if args.scheduler:
        from .farm import run_on_cluster  # imports distributed: only for --scheduler

        where = f"on the Dask cluster at {args.scheduler}"
        print(f"{invocation.name} batch: {args.batch_command} on {_files(len(to_run))} {where}"
              + (f" ({len(skipped)} done already)" if skipped else ""), file=heading, flush=True)
        ran = run_on_cluster(invocation, args, to_run, argv, run, len(skipped)) if to_run else []
        if ran is None:  # the scheduler could not be reached: said already
            return EXIT_SCHEDULER
    else:
        jobs = min(args.jobs, max(len(to_run), 1))
        print(f"{invocation.name} batch: {args.batch_command} on {_files(len(to_run))}, {jobs} at a time"
              + (f" ({len(skipped)} done already)" if skipped else ""), file=heading, flush=True)
        ran = _run_workers(invocation, to_run, argv, args, run, len(skipped)) if to_run else []
    by_path = {o.path: o for o in [*skipped, *ran]}
    outcomes = [by_path[path] for path in files]
    return finish(invocation, args, outcomes, options)


def finish(invocation: Invocation, args: argparse.Namespace, outcomes: list[Outcome], options: list[str]) -> int:
    """The summary (not with ``--json``) and the batch's exit code."""
    usage = next((o for o in outcomes if o.code == EXIT_USAGE), None)
    if usage is not None:  # the command's options are wrong: the same for every file
        print(usage.output.rstrip(), file=sys.stderr, flush=True)
        return EXIT_USAGE
    if not args.json:
        print_summary(args.batch_command, outcomes, saving="--save" in options)
    signum = stop.requested()
    if signum is not None:
        never = sum(o.code is None for o in outcomes)
        if "--save" in options:
            saved = sum(o.saved for o in outcomes)
            done = f"{saved} saved, {len(outcomes) - saved - never} not saved"
        else:
            done = f"{sum(o.ok for o in outcomes)} finished, {sum(o.stopped for o in outcomes)} stopped"
        error(invocation, f"stopped by {stop_reason(signum)}: of {_files(len(outcomes))}, {done}, "
              f"{never} never started", "batch")
        return stop.code(signum)
    failed = sum(not o.ok for o in outcomes)
    if failed:
        error(invocation, f"{failed} of {_files(len(outcomes))} failed", "batch")
        return EXIT_FAILED
    return EXIT_OK
