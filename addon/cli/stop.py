"""Stopping in order on Ctrl-C, SIGTERM and SIGHUP (docs/batch.md, "Stopping a run").

No bpy here: the batch parent uses it too.

A run is stopped only where stopping loses nothing:

- ``bin/shading-models`` blocks the stop signals while Blender starts (:func:`block`):
  ``import bpy`` runs Python code that swallows a KeyboardInterrupt or crashes after one
  (measured with bpy 5.0.1: exit 0 with the file baked and saved, or 139).
- :func:`install` then sets handlers that only note the first signal, and unblocks them;
  a signal that came during start-up arrives now. The command looks at :func:`requested`
  before opening the file and before saving it: a save that has begun always finishes.
- Only inside :func:`raising` (around the operator) does the first signal raise
  :class:`Stopped`, a KeyboardInterrupt: the add-on's own clean-ups (``except
  BaseException``) put the data back and remove half-written image files.
- A second signal is only noted, so it cannot break a clean-up under way.
- At the end the process ends by the signal it got, after its clean-up
  (``blender_env.leave``), so a shell reports 128 + N and a calling script stops as well.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator

from .exit_codes import STOP_SIGNALS

# How long a batch gives a worker it stopped (a timeout, a second signal aside) to end in
# order before it kills it: a save under way finishes, and a kill can lose no saved file
# (saving.py writes beside the file and renames).
GRACE_SECONDS = 10


class Stopped(KeyboardInterrupt):
    """Raised in :func:`raising` by the first stop signal."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _State:
    signum: int | None = None  # the first stop signal received
    raising = False
    listeners: list[Callable[[int], None]] = []


def block() -> None:
    """Hold the stop signals back (they stay pending) until :func:`install`."""
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """The stop signals blocked in this thread for the block, then as they were: a process
    started inside it is born with them blocked (a signal mask survives exec) until its own
    :func:`install`. The batch starts its workers so: a Ctrl-C passed on to a worker whose
    Python had not reached :func:`block` yet raised KeyboardInterrupt there (a stranger's
    pass, 2 runs in about 20: "FAILED (exit 1), 0.0 s: KeyboardInterrupt")."""
    before = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _handle(signum: int, _frame) -> None:
    first = _State.signum is None
    if first:
        _State.signum = signum
    for listener in _State.listeners:
        listener(signum)
    if first and _State.raising:
        raise Stopped(signum)


def install() -> None:
    """Note stop signals from now on, and let through those held back by :func:`block`.

    A signal the caller ignores stays ignored, as Python leaves an ignored SIGINT: nohup's
    SIGHUP, the SIGINT of a script's background job (a stranger's find: the run stopped on a
    late SIGINT that its shell meant it not to get, and lost an early one). Ignored signals
    held back are dropped when let through."""
    for signum in STOP_SIGNALS:
        if signal.getsignal(signum) != signal.SIG_IGN:
            signal.signal(signum, _handle)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


@contextlib.contextmanager
def listening(listener: Callable[[int], None]) -> Iterator[None]:
    """Call ``listener(signum)`` from the handler on each stop signal in this block (it must
    not print: the handler may run in the middle of a print). Installs the handlers for the
    block if they were not (``blender --command … batch``), and puts the old ones back."""
    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    ours = all(handler is _handle for handler in previous.values())
    if not ours:
        install()
    _State.listeners.append(listener)
    try:
        yield
    finally:
        _State.listeners.remove(listener)
        if not ours:
            for signum, handler in previous.items():
                if handler is not None:
                    signal.signal(signum, handler)


def requested() -> int | None:
    """The first stop signal received, or None."""
    return _State.signum


@contextlib.contextmanager
def raising() -> Iterator[None]:
    """Let the first stop signal raise :class:`Stopped` in this block (also one already received)."""
    _State.raising = True
    try:
        if _State.signum is not None:
            raise Stopped(_State.signum)
        yield
    finally:
        _State.raising = False


def code(signum: int) -> int:
    """The exit code that stands for a stop by ``signum`` (130 for SIGINT), as shells report it."""
    return 128 + signum
