"""``batch --scheduler tcp://HOST:PORT``: one Dask task per file on a cluster (docs/farm.md).

Dask's ``distributed`` is imported only here, and only when ``--scheduler`` is given: inside
Blender, where it is not installed, the rest of the command line works as before.

Each task runs the very command a local batch worker runs (``invocation.worker``: the
launcher again, one bpy per process) as a child process of the Dask worker, on storage
every machine sees at the same paths. The parent prints each file as it finishes and
ends with the local batch's summary and exit codes (``outcomes``, ``batch.finish``).

Faults, and why each is safe:

- A Dask worker killed mid-task: the scheduler gives the task to another worker. The
  orphaned child is sent SIGTERM by the kernel (``PR_SET_PDEATHSIG`` in bin/shading-models,
  through ``PARENT_VARIABLE``) and stops as a local worker does: unsaved, or, if its save
  had begun, saved whole. The retry's command holds the file (``lock``) only after the
  orphan let it go; when the manifest then says this run already finished the file (the
  orphan's save completed), it says so instead of baking the file a second time.
- A worker that cannot see the storage (another mount, a missing folder): its task says
  so at once, naming the worker and the path, and the file goes to the other workers;
  it fails only when no worker can see it. A blind worker no longer eats the queue
  failing every file in a second.
- A scheduler that cannot be reached: :func:`run_on_cluster` says so within
  :data:`CONNECT_SECONDS` and the batch exits with ``EXIT_SCHEDULER``. One lost while
  the batch runs: the batch prints its summary, with the files whose manifest says they
  were finished (and saved), and exits with ``EXIT_SCHEDULER``; the running tasks,
  which can no longer hear from the batch, stop their child in order.
- Ctrl-C or SIGTERM to the batch: a Dask ``Event`` tells the running tasks to pass SIGTERM
  to their child, which stops in order; tasks no worker has started are cancelled (also
  on a cluster with no workers, where they would wait forever). A second signal, or a
  child not ended :data:`~stop.GRACE_SECONDS` later, is killed (SIGKILL).
- ``--timeout``: the task stops its child the same way past it; the file fails.
- Dask's memory limit (``dask worker --memory-limit``) covers the worker process, not the
  Blender each task starts (bpy 5.0.1: 275 MiB resident for a flat bake of a small file,
  467 MiB for a 2048² image bake): the batch says so when the workers have one.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from . import manifest, outcomes, stop
from .batch_input import output_option
from .exit_codes import EXIT_FAILED, EXIT_SCHEDULER, stop_reason
from .invocation import Invocation, error
from .outcomes import Outcome, never_started, print_progress

CONNECT_SECONDS = 5  # how long an unreachable scheduler may take to be reported
_POLL_SECONDS = 0.25


def task():
    """The task function, made here so that Dask sends it by value: the workers do not have
    this module, and a function defined in another's body is not picklable by reference, so
    Dask's serializer falls back to cloudpickle, which sends its code."""

    def run_file(command: list[str], path: str, cwd: str, environment: dict[str, str], events: tuple[str, str],
                 needs: list[tuple[str, str]], needs_cwd: bool, timeout: float | None, grace: float) -> dict:
        """The task: run ``command`` on ``path`` in a child process of this Dask worker.

        Only the standard library and ``distributed`` are imported, inside (see :func:`task`).
        Returns the child's exit code (-N: signal N), its output and the time it took;
        ``blind`` (this worker, and what it cannot see of ``needs``: (what, path) pairs the
        submitter sees) without running anything; or ``never`` when the batch was stopped
        before this file started.
        """
        import os
        import signal
        import socket
        import subprocess
        import threading
        import time

        from distributed import Event, get_worker

        started = time.monotonic()

        def worker_name() -> str:
            try:
                return f"{get_worker().address} on {socket.gethostname()}"
            except ValueError:
                return socket.gethostname()

        missing = [(what, need) for what, need in needs if not os.path.exists(need)]
        if not os.path.isdir(cwd):
            if needs_cwd:
                missing.append(("the folder the batch was started in (its paths are relative)", cwd))
            cwd = os.path.dirname(path) if os.path.isabs(path) else "/"
        if missing:
            return {"blind": worker_name(), "missing": missing}
        stop_event, kill_event = (Event(name) for name in events)

        def is_set(event) -> bool:
            try:
                return event.is_set()
            except Exception:  # the scheduler is gone: nobody can tell this task to go on
                return True

        if is_set(stop_event):  # the batch was stopped before this file started
            return {"never": True}
        # batch.PARENT_VARIABLE, spelt out: this function cannot import it.
        env = {**os.environ, **environment, "SHADING_MODELS_BATCH_PARENT": str(os.getpid())}
        child = subprocess.Popen(
            command, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, errors="replace", process_group=0,
        )
        output: dict[str, str] = {}

        def collect() -> None:
            output["out"], output["err"] = child.communicate()

        reader = threading.Thread(target=collect, daemon=True)
        reader.start()
        signalled_at = None
        timed_out = killed = False
        while reader.is_alive():
            reader.join(0.5)
            if not reader.is_alive():
                break
            now = time.monotonic()
            if signalled_at is None and timeout is not None and now - started > timeout:
                timed_out = True
            if signalled_at is None and (timed_out or is_set(stop_event)):
                signalled_at = now
                child.send_signal(signal.SIGTERM)  # it stops in order: a save under way finishes
            if not killed and signalled_at is not None and (now - signalled_at > grace or is_set(kill_event)):
                killed = True
                child.send_signal(signal.SIGKILL)
        return {"code": child.returncode, "seconds": time.monotonic() - started, "timed_out": timed_out,
                "killed": killed, **output}

    return run_file


def _outcome(invocation: Invocation, path: str, future, run: str, timeout: float | None) -> Outcome:
    """What one task did, as the local batch's ``Outcome``."""
    if future.status == "cancelled":
        return never_started(path)
    if future.status == "error":  # e.g. KilledWorker: its workers died too often
        failure = future.exception()
        return Outcome(path, EXIT_FAILED, 0.0, f"the cluster gave up on it: {type(failure).__name__}: {failure}")
    result = future.result()
    if result.get("never"):
        return never_started(path)
    outcome = outcomes.from_output(path, result["code"], result["seconds"], result["out"], result["err"],
                                   invocation.name, run)
    if result["timed_out"]:
        outcome.timed_out = True
        outcome.message = f"timed out after {timeout:g} s (--timeout): " + (
            f"killed: it had not stopped {stop.GRACE_SECONDS} s after SIGTERM" if result["killed"] else outcome.message)
    elif result["killed"]:
        outcome.killed_on_stop = True
        outcome.message = (f"killed after the stop signal (a second signal, or it had not stopped "
                           f"{stop.GRACE_SECONDS} s later); {outcome.message}")
    return outcome


def _relative(path: str, options: list[str]) -> bool:
    """Whether a worker needs the batch's folder: a relative file, or a relative --output."""
    pattern = output_option(options)
    return not os.path.isabs(path) or (pattern is not None and not pattern.startswith("//")
                                       and not os.path.isabs(pattern))


def _needs(command: list[str], path: str, environment: dict[str, str]) -> list[tuple[str, str]]:
    """What a worker must see, as this process sees it: the Python, the launcher, the zip, the file."""
    needs = [("the program", command[0])]
    if len(command) > 1 and os.path.isabs(command[1]):  # bin/shading-models: its Python, then itself
        needs.append(("the launcher", command[1]))
    zip_path = environment.get("SHADING_MODELS_ZIP")
    if zip_path:
        needs.append(("the extension's zip", zip_path))
    if os.path.exists(path):  # a file missing here too is the command's to report
        needs.append(("the .blend file", os.path.abspath(path)))
    return needs


def _memory_note(invocation: Invocation, workers: dict) -> None:
    limits = sorted({w.get("memory_limit") for w in workers.values() if w.get("memory_limit")})
    if limits:
        print(f"{invocation.name} batch: note: the workers' memory limit ({limits[0] / 2**20:,.0f} MiB) covers the "
              "Dask worker process, not the Blender each task starts (measured: 275 MiB resident for a small file, "
              "467 MiB for a 2048² image bake, more for bigger ones): give the machines that memory besides",
              file=sys.stderr, flush=True)


def run_on_cluster(invocation: Invocation, args: argparse.Namespace, files: list[str], argv: list[str], run: str,
                   first: int) -> tuple[list[Outcome], str | None] | None:
    """Every file as one task on the cluster at ``args.scheduler``, and what was lost (the
    scheduler, while the batch ran) or None; None when it cannot be reached."""
    try:
        import distributed
    except ImportError:
        error(invocation, "--scheduler needs Dask's distributed (pip install distributed; make venv installs it)",
              "batch")
        return None
    # Dask logs a lost scheduler as tracebacks on stderr; the batch says it in words itself.
    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name.startswith("distributed"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        client = distributed.Client(args.scheduler, timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError, ValueError) as failure:
        error(invocation, f"cannot reach the Dask scheduler at {args.scheduler} within {CONNECT_SECONDS} s: "
              f"{failure}", "batch")
        return None
    try:
        workers = client.scheduler_info().get("workers", {})
        if not workers:
            print(f"{invocation.name} batch: the cluster has no workers yet: the files wait for one "
                  "(Ctrl-C stops the batch)", file=sys.stderr, flush=True)
        _memory_note(invocation, workers)
        cluster = _Cluster(invocation, args, client, argv, run)
        return cluster.run(files, first), cluster.lost
    finally:
        client.close()


class _Cluster:
    """The tasks of one batch on a cluster: submitted, resubmitted away from blind workers,
    stopped on a signal, collected."""

    def __init__(self, invocation: Invocation, args: argparse.Namespace, client, argv: list[str], run: str):
        self.invocation, self.args, self.client, self.argv, self.run_id = invocation, args, client, argv, run
        self.events = (f"shading-models-stop-{run}", f"shading-models-kill-{run}")
        self.environment = {**invocation.worker_environment, manifest.RUN_VARIABLE: run}
        self.cwd = os.getcwd()
        self.blind: dict[str, set[str]] = {}  # file → the workers that cannot see what it needs
        self.run_file = task()
        self.futures: dict = {}  # future → file
        self.attempt = 0
        self.lost: str | None = None

    def submit(self, path: str):
        """One task for ``path``, away from the workers that could not see it; its future."""
        command = self.invocation.worker(path, self.argv)
        avoid = self.blind.get(path, set())
        others = [w for w in self.client.scheduler_info().get("workers", {}) if w not in avoid] if avoid else None
        self.attempt += 1
        future = self.client.submit(
            self.run_file, command, path, self.cwd, self.environment, self.events,
            _needs(command, path, self.environment), _relative(path, self.argv[1:]), self.args.timeout,
            stop.GRACE_SECONDS, key=f"{self.argv[0]}-{os.path.basename(path)}-{self.run_id}-{self.attempt}",
            pure=False, workers=others, allow_other_workers=False,
        )
        self.futures[future] = path
        return future

    def _blind(self, path: str, result: dict):
        """A worker could not see the file's needs: the file goes to the others (the new
        future), or fails when there are none (its outcome)."""
        self.blind.setdefault(path, set()).add(result["blind"].split(" on ")[0])
        what = "; ".join(f"{what} {need}" for what, need in result["missing"])
        print(f"{self.invocation.name} batch: the worker {result['blind']} cannot see {what}: "
              f"{path} goes to another worker", file=sys.stderr, flush=True)
        workers = set(self.client.scheduler_info().get("workers", {}))
        if workers - self.blind[path] and not stop.requested():
            return self.submit(path)
        return Outcome(path, EXIT_FAILED, 0.0, f"no worker can see {what} (the worker {result['blind']} cannot): "
                       "mount the storage at the same path on every worker (docs/farm.md)")

    def run(self, files: list[str], first: int) -> list[Outcome]:
        import distributed

        for path in files:
            self.submit(path)
        ended: dict[str, Outcome] = {}
        pending = set(self.futures)
        stopping = killing = False
        lost = None
        signals = [0]

        def count(_signum: int) -> None:
            signals[0] += 1

        with stop.listening(count):  # the wait below looks at stop.requested()
            while pending:
                signum = stop.requested()
                try:
                    if signum is not None and not stopping:
                        stopping = True
                        for future in self._stop(signum, pending):  # no worker had taken them
                            pending.discard(future)
                            ended[self.futures[future]] = never_started(self.futures[future])
                        if not pending:
                            break
                    if signals[0] > 1 and not killing:
                        killing = True
                        distributed.Event(self.events[1], client=self.client).set()
                    done, pending = distributed.wait(pending, timeout=_POLL_SECONDS, return_when="FIRST_COMPLETED")
                except (TimeoutError, distributed.TimeoutError):
                    if self.client.status not in ("running", "connecting", "newly-created"):
                        lost = "the client lost the Dask scheduler"
                        break
                    continue
                except Exception as failure:  # the scheduler died under the batch
                    lost = f"{type(failure).__name__}: {str(failure).splitlines()[0] if str(failure) else ''}"
                    break
                for future in done:
                    path = self.futures[future]
                    result = future.result() if future.status == "finished" else None
                    if isinstance(result, dict) and "blind" in result:
                        outcome = self._blind(path, result)
                        if not isinstance(outcome, Outcome):  # resubmitted
                            pending.add(outcome)
                            continue
                    else:
                        outcome = _outcome(self.invocation, path, future, self.run_id, self.args.timeout)
                    ended[path] = outcome
                    if outcome.code is not None:
                        print_progress(first + len(ended), first + len(files), outcome, self.args.verbose,
                                       self.args.json)
        if lost is not None:
            self.lost = (f"the Dask scheduler at {self.args.scheduler} was lost while the batch ran ({lost}); "
                         "the summary says what the files' manifests say was finished")
            for path in files:
                if path not in ended:
                    ended[path] = self._after_loss(path)
        return [ended[path] for path in files]

    def _stop(self, signum: int, pending: set) -> list:
        """Running tasks pass SIGTERM to their child; tasks no worker has taken are cancelled
        (returned)."""
        import distributed

        error(self.invocation, f"stopping ({stop_reason(signum)}): the running tasks stop in order "
              "(a save that has begun finishes; a second signal kills them), the others do not start", "batch")
        distributed.Event(self.events[0], client=self.client).set()
        taken = {key for keys in self.client.processing().values() for key in keys}
        untaken = [future for future in pending if future.key not in taken]
        self.client.cancel(untaken)
        return untaken

    def _after_loss(self, path: str) -> Outcome:
        """A file the lost scheduler never reported: finished when its manifest says this run did."""
        record = manifest.find(path, self.argv, self.run_id)
        if record is None:
            return Outcome(path, EXIT_SCHEDULER, 0.0, "unknown: the Dask scheduler was lost first (if a worker "
                           "still runs it, its manifest will say when it finishes)")
        outcome = Outcome(path, 0, 0.0, "finished, as its manifest says: the Dask scheduler was lost before it said so")
        return outcomes.with_record(outcome, record, self.run_id)
