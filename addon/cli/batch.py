"""Batch: one subcommand over many .blend files, each in its own worker process, and a summary.

No bpy here: ``bin/shading-models batch`` runs this without Blender (only the workers start
it), and inside Blender it is the same code.

- Before any file runs: the command's options are parsed (from the operators' RNA, or
  the zip's snapshot of it: ``snapshot``), the files are checked (a second ``--``, a
  backup ``x.blend1`` taken for an option), and outputs that two files would share
  (``--output //bakes/{object}.png`` for ``a/x.blend`` and ``a/y.blend``) are refused:
  one bake would overwrite the other's. Anything wrong ends the batch with 2, nothing run.
- The files are resolved first: the same file given twice (by another path, ``./``, a
  symbolic or hard link: the same inode) runs once, and a line says so.
- The workers are started from this thread, each in its own process group (a Ctrl-C in
  the terminal reaches this process only) with its stdin closed. Each holds its file
  while it reads, bakes and saves it (``lock``), so two batches on one file take turns.
- A stop signal (Ctrl-C, SIGTERM, SIGHUP) is passed on to every worker under way, once;
  no new one starts. Each stops as ``stop.py`` says (a save that has begun finishes); one
  that has not ended :data:`~stop.GRACE_SECONDS` later, or at a second signal, is killed.
  This process prints the summary (what was saved, what stopped unsaved, what never
  started) and ends by the same signal. ``bin/shading-models`` workers are also sent
  SIGTERM by the kernel when this process dies, even by SIGKILL (Linux).
- ``--timeout``: a worker that runs longer is stopped the same way, and its file fails.
- The command's options are also checked by the workers: one that exits with 2 (a usage
  error) ends the batch with 2 and its message after the summary of what ran, and no new
  worker starts.
- Each worker is given the batch's run id (``manifest.RUN_VARIABLE``): a file it finishes
  gets its manifest, which ``--skip-done`` reads on the next run.
- ``--scheduler`` hands the same per-file commands to a Dask cluster instead (``farm``,
  imported only then); the progress lines, summary and exit codes are these (``outcomes``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

from . import manifest, outcomes, stop
from .batch_input import files_problem, shared_outputs, split_files, unique_files
from .exit_codes import EXIT_FAILED, EXIT_OK, EXIT_SCHEDULER, EXIT_USAGE, stop_reason
from .invocation import Invocation, error
from .outcomes import Outcome, files_text, never_started, print_progress

# Read by bin/shading-models in a worker (its copy of the name is there): the parent's pid,
# to be stopped when the parent dies.
PARENT_VARIABLE = "SHADING_MODELS_BATCH_PARENT"
_HELP = ("-h", "--help")


def check_options(invocation: Invocation, argv: list[str]) -> int | None:
    """The command's options parsed before any worker starts: the exit code of a usage error
    (said), else None. From the operators' RNA inside Blender, else from the zip's snapshot;
    when neither is there the workers check them."""
    from . import parser, snapshot

    props = None if "bpy" in sys.modules else snapshot.load()
    if props is None and "bpy" not in sys.modules:
        return None
    worker = Invocation(invocation.name, invocation.prog, invocation.batch_prog, None)
    args = parser.parse(argv, worker, props)
    return args if isinstance(args, int) else None


class _Worker:
    """One worker process, started from this thread; a thread collects its output."""

    def __init__(self, invocation: Invocation, path: str, argv: list[str], done: queue.Queue, run: str):
        self.path = path
        self.invocation = invocation
        self.started = time.monotonic()
        self.signalled_at: float | None = None
        self.killed = False
        self.timed_out: float | None = None
        self.outcome: Outcome | None = None
        self.run = run
        environment = {**os.environ, **invocation.worker_environment, PARENT_VARIABLE: str(os.getpid()),
                       manifest.RUN_VARIABLE: run}
        try:
            # A launcher worker is born with the stop signals blocked, until it can take them in order.
            with stop.held() if invocation.worker_unblocks_stops else contextlib.nullcontext():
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
        seconds = time.monotonic() - self.started
        outcome = outcomes.from_output(self.path, self.process.returncode, seconds, out, err, self.invocation.name,
                                       self.run)
        if self.timed_out is not None:
            outcome.timed_out = True
            how = "killed: it had not stopped " if self.killed else ""
            outcome.message = (f"timed out after {self.timed_out:g} s (--timeout): "
                               + (f"{how}{stop.GRACE_SECONDS} s after SIGTERM" if self.killed else outcome.message))
        elif self.killed:
            outcome.killed_on_stop = True
            outcome.message = (f"killed after the stop signal (a second signal, or it had not stopped "
                               f"{stop.GRACE_SECONDS} s later); {outcome.message}")
        self.outcome = outcome
        done.put(self)

    def stop(self, signum: int) -> None:
        """Pass the stop signal on, once (a second would only be noted by the worker)."""
        if self.process is not None and self.signalled_at is None:
            self.signalled_at = time.monotonic()
            self.process.send_signal(signum)  # does nothing once the worker has been waited for

    def kill(self) -> None:
        if self.process is not None and not self.killed:
            self.killed = True
            self.process.send_signal(signal.SIGKILL)

    def watch(self, timeout: float | None) -> None:
        """The batch's clock: SIGTERM past ``timeout``; SIGKILL when a signalled worker has not
        ended within the grace."""
        now = time.monotonic()
        if timeout is not None and self.timed_out is None and now - self.started > timeout:
            self.timed_out = timeout
            self.stop(signal.SIGTERM)
        if self.signalled_at is not None and now - self.signalled_at > stop.GRACE_SECONDS:
            self.kill()


def _run_workers(invocation: Invocation, files: list[str], argv: list[str], args: argparse.Namespace, run: str,
                 first: int) -> list[Outcome]:
    """Every file through a worker, ``args.jobs`` at a time, until done or stopped; ``first``
    files were already reported (skipped)."""
    jobs = min(args.jobs, max(len(files), 1))
    total = first + len(files)
    pending = deque(files)
    running: dict[str, _Worker] = {}
    done: queue.Queue[_Worker] = queue.Queue()
    ended: dict[str, Outcome] = {}
    announced = usage_failed = False
    signals = [0]

    def pass_on(signum: int) -> None:  # in the signal handler: no printing here
        signals[0] += 1
        for worker in list(running.values()):
            if signals[0] == 1:
                worker.stop(signum)
            else:
                worker.kill()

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
                error(invocation, f"stopping ({stop_reason(signum)}): waiting for {files_text(len(running))} under way "
                      f"(a save that has begun finishes; a second signal kills them); {files_text(len(pending))} "
                      "not started", "batch")
            for worker in list(running.values()):
                worker.watch(args.timeout)
            try:
                worker = done.get(timeout=0.25)  # the wait is cut short by a signal's handler
            except queue.Empty:
                continue
            del running[worker.path]
            ended[worker.path] = outcome = worker.outcome
            if outcome.code == EXIT_USAGE:  # said once, at the end
                usage_failed = True
            else:
                print_progress(first + len(ended), total, outcome, args.verbose, args.json)
    for path in pending:
        ended[path] = never_started(path)
    return [ended[path] for path in files]


def _skip_done(files: list[str], argv: list[str], verbose: bool) -> list[Outcome]:
    """``--skip-done``: the files a batch already finished with ``argv``, unchanged since
    (compared by content: hashed a few at a time, as hashlib lets go of the GIL)."""
    with ThreadPoolExecutor(max_workers=4) as pool:
        reasons = list(pool.map(lambda path: manifest.why_not_done(path, argv), files))
    skipped = []
    for path, reason in zip(files, reasons, strict=True):
        if reason is None:
            outcome = Outcome(path, EXIT_OK, 0.0, f"done already (same options; {manifest.path_for(path)})",
                              skipped=True)
            skipped.append(outcomes.with_record(outcome, manifest.find(path, argv)))
        elif verbose:
            print(f"{path}: runs: {reason}", file=sys.stderr, flush=True)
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
    if any(option in _HELP for option in options):  # the command's own help
        code = check_options(invocation, [args.batch_command, "--help"])
        if code is not None:
            return code
        return subprocess.run(invocation.worker(None, [args.batch_command, "--help"]), check=False).returncode
    problem = files_problem(options, given) or ("" if given else "no .blend files given (they come last, or "
                                                 "after '--')")
    if problem:
        error(invocation, problem, "batch")
        return EXIT_USAGE
    code = check_options(invocation, argv)
    if code is not None:
        return code
    files, duplicates = unique_files(given)
    heading = sys.stderr if args.json else sys.stdout  # --json: stdout holds JSON lines only
    problem = shared_outputs(options, files)
    if problem:
        error(invocation, problem, "batch")
        return EXIT_USAGE
    for duplicate, first in duplicates:
        print(f"{invocation.name} batch: {duplicate} is the same file as {first}: it runs once", file=heading,
              flush=True)
    skipped = _skip_done(files, argv, args.verbose) if args.skip_done else []
    to_run = [path for path in files if path not in {o.path for o in skipped}]
    for index, outcome in enumerate(skipped, 1):
        print_progress(index, len(files), outcome, args.verbose, args.json)
    run = uuid.uuid4().hex  # the manifests this batch writes say so (a retried farm task reads it)
    if args.skip_done:  # a worker that waited for its file looks again: another batch may have done it
        invocation = replace(invocation, worker_environment={**invocation.worker_environment,
                                                             manifest.SKIP_VARIABLE: "1"})
    if args.scheduler:
        from .farm import run_on_cluster  # imports distributed: only for --scheduler

        where = f"on the Dask cluster at {args.scheduler}"
        print(f"{invocation.name} batch: {args.batch_command} on {files_text(len(to_run))} {where}"
              + (f" ({len(skipped)} done already)" if skipped else ""), file=heading, flush=True)
        reached = run_on_cluster(invocation, args, to_run, argv, run, len(skipped)) if to_run else ([], None)
        if reached is None:  # the scheduler could not be reached: said already
            return EXIT_SCHEDULER
        ran, lost = reached
    else:
        jobs = min(args.jobs, max(len(to_run), 1))
        print(f"{invocation.name} batch: {args.batch_command} on {files_text(len(to_run))}, {jobs} at a time"
              + (f" ({len(skipped)} done already)" if skipped else ""), file=heading, flush=True)
        ran, lost = _run_workers(invocation, to_run, argv, args, run, len(skipped)) if to_run else [], None
    by_path = {o.path: o for o in [*skipped, *ran]}
    return finish(invocation, args, [by_path[path] for path in files], options, lost)


def finish(invocation: Invocation, args: argparse.Namespace, ended: list[Outcome], options: list[str],
           lost: str | None = None) -> int:
    """The summary (with ``--json``: a line for each file that never started) and the batch's
    exit code. ``lost``: the cluster was lost (EXIT_SCHEDULER), said last."""
    usage = next((o for o in ended if o.code == EXIT_USAGE), None)
    ran = [o for o in ended if o.code is not None and o is not usage]
    if args.json:
        for outcome in ended:
            if outcome.code is None:
                print(outcomes.as_json(outcome), flush=True)
    elif usage is None or ran:
        outcomes.print_summary(args.batch_command, ended, saving="--save" in options)
    if usage is not None:  # a usage error (the command's options, or one file's): said once
        print(usage.output.rstrip(), file=sys.stderr, flush=True)
        return EXIT_USAGE
    if lost is not None:
        error(invocation, lost, "batch")
        return EXIT_SCHEDULER
    signum = stop.requested()
    if signum is not None:
        never = sum(o.code is None for o in ended)
        if "--save" in options:
            saved = sum(o.saved for o in ended)
            done = f"{saved} saved, {len(ended) - saved - never} not saved"
        else:
            failed = sum(o.code is not None and not o.ok and not o.stopped for o in ended)
            done = f"{sum(o.ok for o in ended)} finished, " + (f"{failed} failed, " if failed else "") + \
                f"{sum(o.stopped for o in ended)} stopped"  # every file counted once (a failed one was in none)
        error(invocation, f"stopped by {stop_reason(signum)}: of {files_text(len(ended))}, {done}, "
              f"{never} never started", "batch")
        return stop.code(signum)
    failed = sum(not o.ok for o in ended)
    if failed:
        error(invocation, f"{failed} of {files_text(len(ended))} failed", "batch")
        return EXIT_FAILED
    return EXIT_OK
