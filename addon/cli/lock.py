"""Holding a .blend while one command reads, bakes and saves it, so two runs cannot interleave.

Two runs that both ``--save`` one file (two batches, a batch and a farm task, two shells)
each read the file, bake and save: the second save rotated the first into ``FILE.blend1``
and the file from before both was lost. Now every run that saves (and every batch run,
which writes the file's manifest) takes an exclusive ``flock`` on the .blend itself
before it opens it and keeps it until it has saved; another such run waits, says so, and
reads the file the first one saved. A stop signal while waiting stops the run before it
opened anything.

Blender's save writes a new file and renames it over the old one, so a run that waited
may hold the lock of a file that is no longer at the path: it then locks the new one.
The lock lives with the open descriptor, so it is released however the process ends,
SIGKILL included. No bpy here.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Callable, Iterator

from . import stop

_POLL_SECONDS = 0.1


class Stopped(Exception):
    """A stop signal came while waiting for the file."""


def _open(path: str) -> int | None:
    """A descriptor to lock ``path`` by (read-write where allowed: NFS's emulation of flock
    wants it), None when it cannot be opened (a missing file: the command says so)."""
    for flags in (os.O_RDWR, os.O_RDONLY):
        try:
            return os.open(path, flags | os.O_CLOEXEC)
        except PermissionError:
            continue
        except OSError:
            return None
    return None


def _still_there(fd: int, path: str) -> bool:
    try:
        held, current = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (held.st_dev, held.st_ino) == (current.st_dev, current.st_ino)


def acquire(path: str, waiting: Callable[[], None]) -> int | None:
    """Lock ``path`` (its target, for a link) exclusively, waiting as long as another run
    holds it (``waiting()`` is called once when it does); the descriptor that holds it, or
    None when the file cannot be locked (not there, or a file system without locks).
    Raises :class:`Stopped` on a stop signal while waiting."""
    target = os.path.realpath(path)
    said = False
    while True:
        fd = _open(target)
        if fd is None:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            if not said:
                said = True
                waiting()
            if stop.requested() is not None:
                raise Stopped() from None
            time.sleep(_POLL_SECONDS)
            continue
        except OSError:  # no locks here (ENOLCK, a read-only file on NFS): the run goes on unheld
            os.close(fd)
            return None
        if _still_there(fd, target):
            return fd
        os.close(fd)  # saved and replaced while this run waited: hold the new file


class Hold:
    """The descriptors that hold a file: the one locked first, and the new file a save puts
    at its path (:meth:`adopt`), so another run cannot take the path between the rename and
    the end of this run."""

    def __init__(self, fd: int | None):
        self.fds = [] if fd is None else [fd]

    def adopt(self, path: str) -> None:
        """Hold ``path`` too, a new file nobody else has opened yet (before it is renamed into place)."""
        if not self.fds:
            return  # the file was never held: nothing to keep held
        fd = _open(path)
        if fd is None:
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return
        self.fds.append(fd)

    def release(self) -> None:
        while self.fds:
            os.close(self.fds.pop())


@contextlib.contextmanager
def holding(path: str, waiting: Callable[[], None]) -> Iterator[Hold]:
    """:func:`acquire` for a block; released at its end."""
    hold = Hold(acquire(path, waiting))
    try:
        yield hold
    finally:
        hold.release()
