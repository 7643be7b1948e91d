"""``batch --scheduler tcp://HOST:PORT``: one Dask task per file on a cluster (docs/farm.md).

Dask's ``distributed`` is imported only here, and only when ``--scheduler`` is given: inside
Blender, where it is not installed, the rest of the command line works as before.

Each task runs the very command a local batch worker runs (``invocation.worker``: the
launcher again, one bpy per process) as a child process of the Dask worker, on storage
every machine sees at the same paths. The parent prints each file as it finishes and
ends with the local batch's summary and exit codes (``batch.finish``).

Faults, and why each is safe:

- A Dask worker killed mid-task: the scheduler gives the task to another worker. The
  orphaned child is sent SIGTERM by the kernel (``PR_SET_PDEATHSIG`` in bin/shading-models,
  through ``PARENT_VARIABLE``) and stops as a local worker does: unsaved, or, if its save
  had begun, saved whole (Blender writes ``FILE.blend@`` and renames it). The retry first
  takes an exclusive ``flock`` on ``FILE.blend.shading-models.lock`` that the child
  inherits, so it waits until the orphan has exited; then, if the manifest says this run
  already finished the file (the orphan's save completed), it reports that instead of
  baking the file a second time into the same output.
- A scheduler that cannot be reached: :func:`run_on_cluster` says so within
  :data:`CONNECT_SECONDS` and the batch exits with ``EXIT_SCHEDULER``.
- Ctrl-C or SIGTERM to the batch: a Dask ``Event`` tells the running tasks to pass SIGTERM
  to their child, which stops in order, and the tasks not yet started to return unrun.
"""

from __future__ import annotations

import argparse
import os

from . import stop
from .batch import _SAVED, Outcome, _message, print_progress, with_record
from .exit_codes import EXIT_FAILED, stop_reason
from .invocation import Invocation, error
from .manifest import RUN_VARIABLE

CONNECT_SECONDS = 5  # how long an unreachable scheduler may take to be reported
_POLL_SECONDS = 0.25


def task():
    """The task function, made here so that Dask sends it by value: the workers do not have
    this module, and a function defined in another's body is not picklable by reference, so
    Dask's serializer falls back to cloudpickle, which sends its code."""

    def run_file(command: list[str], path: str, cwd: str, environment: dict[str, str], run: str,
                 stop_event: str) -> dict:
        """The task: run ``command`` on ``path`` in a child process of this Dask worker.

        Only the standard library and ``distributed`` are imported, inside (see :func:`task`).
        Returns the child's exit code (-N: signal N), its output and the time it took, or,
        when this run already finished the file (a retry after the first attempt's worker
        died), ``done_before`` with the manifest.
        """
        import fcntl
        import json
        import os
        import signal
        import subprocess
        import threading
        import time

        from distributed import Event

        started = time.perf_counter()
        blend = os.path.abspath(os.path.join(cwd, path))
        event = Event(stop_event)
        try:  # a missing file or an unwritable folder gets no lock: the command says what is wrong
            lock = open(blend + ".shading-models.lock", "a") if os.path.isfile(blend) else None  # noqa: SIM115
        except OSError:
            lock = None
        try:
            if lock is not None:
                # Waits for a child of an earlier attempt (it holds the lock through its
                # inherited descriptor) to exit: its save, if begun, finishes first.
                fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
            try:
                with open(blend + ".shading-models.json", encoding="utf-8") as stream:
                    record = json.load(stream)
            except (OSError, ValueError):
                record = None
            if isinstance(record, dict) and record.get("run") == run:
                return {"done_before": record, "code": 0, "seconds": time.perf_counter() - started, "out": "", "err": ""}
            if event.is_set():  # the batch was stopped before this file started
                return {"never": True}
            # batch.PARENT_VARIABLE and manifest.SUFFIX, spelt out: this function cannot import them.
            env = {**os.environ, **environment, "SHADING_MODELS_BATCH_PARENT": str(os.getpid())}
            child = subprocess.Popen(
                command, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                text=True, errors="replace", pass_fds=() if lock is None else (lock.fileno(),), process_group=0,
            )
            output: dict[str, str] = {}

            def collect() -> None:
                output["out"], output["err"] = child.communicate()

            reader = threading.Thread(target=collect, daemon=True)
            reader.start()
            signalled = False
            while reader.is_alive():
                reader.join(0.5)
                if not signalled and reader.is_alive() and event.is_set():
                    signalled = True
                    child.send_signal(signal.SIGTERM)  # it stops in order: a save under way finishes
            return {"code": child.returncode, "seconds": time.perf_counter() - started, **output}
        finally:
            if lock is not None:
                lock.close()

    return run_file


def _outcome(invocation: Invocation, path: str, future, run: str) -> Outcome:
    """What one task did, as the local batch's ``Outcome``."""
    if future.status == "cancelled":
        return Outcome(path, None, 0.0, "never started")
    if future.status == "error":  # e.g. KilledWorker: its workers died too often
        failure = future.exception()
        return Outcome(path, EXIT_FAILED, 0.0, f"the cluster gave up on it: {type(failure).__name__}: {failure}")
    result = future.result()
    if result.get("never"):
        return Outcome(path, None, 0.0, "never started")
    if "done_before" in result:
        record = result["done_before"]
        saved = record.get("blend") is not None and "--save" in record.get("argv", [])
        outcome = Outcome(path, 0, result["seconds"], "finished by an earlier attempt whose worker died: not redone",
                          saved=saved)
        return with_record(outcome, record)
    out, err = result["out"], result["err"]
    outcome = Outcome(path, result["code"], result["seconds"], _message(result["code"], out, err, invocation.name),
                      out + err, bool(_SAVED.search(out)))
    return with_record(outcome, run=run)


def run_on_cluster(invocation: Invocation, args: argparse.Namespace, files: list[str], argv: list[str], run: str,
                   first: int) -> list[Outcome] | None:
    """Every file as one task on the cluster at ``args.scheduler``; None when it cannot be reached."""
    try:
        import distributed
    except ImportError:
        error(invocation, "--scheduler needs Dask's distributed (pip install distributed; make venv installs it)",
              "batch")
        return None
    try:
        client = distributed.Client(args.scheduler, timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError, ValueError) as failure:
        error(invocation, f"cannot reach the Dask scheduler at {args.scheduler} within {CONNECT_SECONDS} s: "
              f"{failure}", "batch")
        return None
    stop_event = f"shading-models-stop-{run}"
    environment = {**invocation.worker_environment, RUN_VARIABLE: run}
    cwd = os.getcwd()
    try:
        run_file = task()
        futures = {
            client.submit(run_file, invocation.worker(path, argv), path, cwd, environment, run, stop_event,
                          key=f"{argv[0]}-{os.path.basename(path)}-{run}-{index}", pure=False): path
            for index, path in enumerate(files)
        }
        return _collect(invocation, args, client, futures, files, first, stop_event, run)
    finally:
        client.close()


def _collect(invocation, args, client, futures: dict, files: list[str], first: int, stop_event: str,
             run: str) -> list[Outcome]:
    """Print each file as its task ends; on a stop signal, stop the cluster's work in order."""
    import distributed

    outcomes: dict[str, Outcome] = {}
    pending = set(futures)
    stopping = False
    with stop.listening(lambda signum: None):  # the wait below looks at stop.requested()
        while pending:
            signum = stop.requested()
            if signum is not None and not stopping:
                stopping = True
                error(invocation, f"stopping ({stop_reason(signum)}): the running tasks stop in order "
                      f"(a save that has begun finishes), the others do not start", "batch")
                # Running tasks pass SIGTERM to their child; tasks that start later return at once.
                distributed.Event(stop_event, client=client).set()
            try:
                done, pending = distributed.wait(pending, timeout=_POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for future in done:
                path = futures[future]
                outcomes[path] = outcome = _outcome(invocation, path, future, run)
                if outcome.code is not None:
                    print_progress(first + len(outcomes), first + len(files), outcome, args.verbose, args.json)
    return [outcomes[path] for path in files]
