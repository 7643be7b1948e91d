"""Blender's own lines on standard output while it opens or saves a file, sifted.

Blender prints from C straight to file descriptor 1: its log (``00:01.635  blend  | Read
blend: "…"``) on every open, ``Info: Saved copy as "…"`` for the save's temporary file.
:func:`sifted` sends descriptor 1 to a temporary file for a block and then prints the
lines ``keep`` accepts, in order, so a command shows what matters (Blender's warnings and
errors) and, without ``--verbose``, not its log. No bpy here.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterator

# Blender's log lines: with a time stamp, the log's name and a bar (CLOG, Blender 5), and
# Blender 4.5's plain "Read blend: …".
LOG_LINE = re.compile(r"^(\d\d:\d\d\.\d{3}\s+\S+\s+\||Read blend: )")


def _flush() -> None:
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    with contextlib.suppress(Exception):  # C's own buffer, which Blender's prints fill
        ctypes.CDLL(None).fflush(None)


def _descriptor() -> int | None:
    try:
        return sys.stdout.fileno()
    except (OSError, ValueError, AttributeError):  # pytest's capture and the like: nothing to sift
        return None


@contextlib.contextmanager
def sifted(keep: Callable[[str], bool]) -> Iterator[list[str]]:
    """Hold back what is printed to standard output in the block; afterwards print the lines
    ``keep`` accepts. Yields the list of all the lines (filled at the end)."""
    lines: list[str] = []
    fd = _descriptor()
    if fd is None:
        yield lines
        return
    _flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), fd)
        try:
            yield lines
        finally:
            _flush()
            os.dup2(saved, fd)
            os.close(saved)
            capture.seek(0)
            lines += capture.read().decode("utf-8", "replace").splitlines()
            for line in lines:
                if keep(line):
                    print(line)
            _flush()
