"""Standard output that a closed pipe cannot break (``bin/shading-models … | head -1``).

No bpy here: the batch parent uses it too.

Python ignores SIGPIPE, so a write to a pipe nobody reads raises BrokenPipeError: from a
progress line in the middle of a bake that would fail the bake and lose the work. After
:func:`tolerate_closed_pipes`, the first such error points the stream's file descriptor at
the null device (Blender's own C-level prints go there too from then on) and the run goes
on: its exit code still says how it went.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from collections.abc import Iterator


class _Tolerant:
    """A text stream whose writes and flushes go to the null device once its reader is gone."""

    def __init__(self, stream):
        self._stream = stream
        self.closed_pipe = False

    def _redirect(self) -> None:
        self.closed_pipe = True
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, self._stream.fileno())
        finally:
            os.close(null)

    def _guard(self, action):
        try:
            return action()
        except OSError as failure:
            if not isinstance(failure, BrokenPipeError) and failure.errno != errno.EPIPE:
                raise
            self._redirect()
            try:  # what was buffered goes to the null device now
                return action()
            except OSError:
                return None

    def write(self, text: str) -> int:
        self._guard(lambda: self._stream.write(text))
        return len(text)

    def flush(self) -> None:
        self._guard(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def tolerate_closed_pipes() -> dict:
    """Wrap ``sys.stdout`` and ``sys.stderr`` (once); returns the streams replaced."""
    replaced = {}
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, _Tolerant) and _has_fd(stream):
            replaced[name] = stream
            setattr(sys, name, _Tolerant(stream))
    return replaced


@contextlib.contextmanager
def closed_pipes_tolerated() -> Iterator[None]:
    """:func:`tolerate_closed_pipes` for a block (``blender --command``: Blender goes on after it)."""
    replaced = tolerate_closed_pipes()
    try:
        yield
    finally:
        for name, stream in replaced.items():
            setattr(sys, name, stream)


def _has_fd(stream) -> bool:
    try:
        stream.fileno()
    except (OSError, ValueError, AttributeError):  # pytest's capture, io.StringIO …
        return False
    return True
