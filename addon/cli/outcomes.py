"""What a batch says about each file: its outcome, the line printed as it ends, the summary.

Shared by the local batch (``batch``) and the Dask one (``farm``), which import this and
never each other's private names. No bpy here: the batch parent runs without Blender.
"""

from __future__ import annotations

import json
import os
import re
import unicodedata
from dataclasses import dataclass, field

from . import manifest
from .exit_codes import EXIT_OK, STOP_SIGNALS, describe

SAVED = re.compile(r'^Info: Saved (copy as )?"', re.MULTILINE)  # the report of a save
# Lines a worker prints that the summary repeats: the message would otherwise drop them.
NOTHING_SAVED = "nothing saved: add"  # the command changed the open file only
NEWER_FILE = "was saved by a newer Blender"  # Blender: "expect loss of data"
NO_MANIFEST = "cannot write the manifest"  # --skip-done will redo the file
HINTS = (NOTHING_SAVED, NEWER_FILE, NO_MANIFEST)
MESSAGE_WIDTH = 100  # of the summary's message column; --verbose shows whole reports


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
    timed_out: bool = False  # stopped by the batch's --timeout
    killed_on_stop: bool = False  # killed by the batch after a stop signal (a second one, or the grace over)

    @property
    def ok(self) -> bool:
        return self.code == EXIT_OK and not self.timed_out

    @property
    def stopped(self) -> bool:
        return (self.code is not None and not self.timed_out
                and (self.killed_on_stop or -self.code in STOP_SIGNALS or self.code - 128 in STOP_SIGNALS))

    @property
    def status(self) -> str:
        if self.code is None:
            return "not run"
        if self.skipped:
            return "skipped"
        return "ok" if self.ok else "stopped" if self.stopped else "FAILED"


def never_started(path: str, why: str = "never started") -> Outcome:
    return Outcome(path, None, 0.0, why)


def message(code: int, stdout: str, stderr: str, prefix: str) -> str:
    """The line that says what happened: our error line, else the last report, with the
    worker's hints (:data:`HINTS`) that the summary would otherwise drop."""
    errors = [line for line in stderr.splitlines() if line.startswith(prefix) and ": error: " in line]
    if errors:
        return errors[-1].split(": error: ", 1)[-1]
    saved = [line for line in stdout.splitlines() if SAVED.match(line)]
    reports = [line for line in stdout.splitlines() if line.startswith(("Info: ", "Error: ")) and line not in saved]
    if code < 0:  # ended by a signal without saying why: the signal says it
        return describe(code)
    if code != EXIT_OK:
        lines = [line for line in stderr.splitlines() if line.strip()] or reports
        return lines[-1] if lines else describe(code)
    text = [reports[-1].removeprefix("Info: ")] if reports else []
    hints = dict.fromkeys(line.removeprefix("Warning: ") for line in stdout.splitlines()
                          if line.startswith("Warning: ") and any(hint in line for hint in HINTS))
    first = [hint for hint in hints if NOTHING_SAVED not in hint]  # what may be lost: before the report
    return "; ".join([*first, *text, *(hint for hint in hints if hint not in first)]) + (
        "; saved the .blend" if saved else "")


def from_output(path: str, code: int, seconds: float, out: str, err: str, prefix: str, run: str) -> Outcome:
    """The outcome of a worker that ran: its exit code and output."""
    outcome = Outcome(path, code, seconds, message(code, out, err, prefix), out + err, bool(SAVED.search(out)))
    return with_record(outcome, run=run)


def with_record(outcome: Outcome, record: dict | None = None, run: str | None = None) -> Outcome:
    """A finished file's objects and outputs, from its manifest: ``record``, else the one this
    batch ``run`` wrote (a file an earlier attempt of the run finished is saved when its
    record says it saved), else the record of the same command (a skipped file's)."""
    if not outcome.ok:
        return outcome
    if record is None:
        record = manifest.find(outcome.path, run=run) if run else None
    if record is None:
        return outcome
    outcome.objects = list(record["objects"])
    outcome.outputs = list(record["outputs"])
    if run and record["run"] == run and record["after"] != record["before"]:
        outcome.saved = True  # by this process, or by an attempt whose worker died
    if outcome.saved:
        outcome.outputs.insert(0, os.path.abspath(outcome.path))
    return outcome


def as_json(outcome: Outcome) -> str:
    """The ``--json`` line of one file."""
    return json.dumps({
        "file": outcome.path, "status": outcome.status.lower(), "exit": outcome.code,
        "objects": outcome.objects, "seconds": round(outcome.seconds, 3), "outputs": outcome.outputs,
        "error": None if outcome.ok else outcome.message,
    })


def files_text(count: int) -> str:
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
    warned = outcome.ok and any(hint in outcome.message for hint in (NEWER_FILE, NO_MANIFEST))
    print(text + (f": {outcome.message}" if outcome.message and (warned or not outcome.ok) else ""), flush=True)
    if verbose:
        for line in outcome.output.splitlines():
            print(f"    {line}")


def columns(text: str) -> int:
    """How many terminal columns ``text`` takes: East Asian wide and full-width characters
    two, combining marks none (a name in 日本語 put its row's columns off by three)."""
    return sum(0 if unicodedata.combining(c) else 2 if unicodedata.east_asian_width(c) in "WF" else 1 for c in text)


def padded(text: str, width: int) -> str:
    """``text`` filled with spaces to ``width`` terminal columns."""
    return text + " " * max(width - columns(text), 0)


def print_summary(command: str, outcomes: list[Outcome], saving: bool) -> None:
    width = max([len("file")] + [columns(o.path) for o in outcomes])
    print(f"\nSummary: {command} on {files_text(len(outcomes))}")
    print(f"  {'file':<{width}}  {'status':<7}  exit  {'saved  ' if saving else ''}{'time':>7}  message")
    for o in outcomes:
        text = o.message if len(o.message) <= MESSAGE_WIDTH else o.message[: MESSAGE_WIDTH - 1] + "…"
        code = "-" if o.code is None else str(o.code)
        saved = f"{'yes' if o.saved else 'no':<5}  " if saving else ""
        time_text = "-" if o.code is None else f"{o.seconds:.1f} s"
        print(f"  {padded(o.path, width)}  {o.status:<7}  {code:>4}  {saved}{time_text:>7}  {text}")
    statuses = ("ok", "skipped", "FAILED", "stopped", "not run")
    counts = {status: sum(o.status == status for o in outcomes) for status in statuses}
    tally = ", ".join(f"{n} {'failed' if status == 'FAILED' else status}" for status, n in counts.items()
                      if n or status in ("ok", "FAILED"))
    if saving:
        tally += f"; {sum(o.saved for o in outcomes)} saved"
    print(tally, flush=True)
