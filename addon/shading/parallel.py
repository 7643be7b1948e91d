"""Chunks of an index range on a thread pool (both cores; numpy releases the GIL in its loops).

A pass over ``n`` items (vertices, faces, samples, rows of texels) is cut into chunks of a
fixed size that does not depend on the number of threads, and each chunk writes its own
slice of the result: the result is then bit-identical whatever the number of threads
(``tests/unit/test_parallel.py`` compares threads=1 with more). ``threads`` is the option
of the bake and preview operators: 0 means every core (``os.cpu_count()``), 1 runs inline.

The setting is held for the duration of a bake by :func:`using` (a plain setting, not
per thread: bakes run one at a time on Blender's main thread); a chunk that itself asks
for chunks (a worker calling :func:`map_chunks`) runs them inline, so a pool never waits on
itself.

A caller that stops waiting (a stopped or failed bake) gives up the chunks not yet started,
and long chunks end early at their next :func:`checkpoint`, so a stop does not wait for
minutes of ambient occlusion under way on the workers.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

_setting = {"threads": 0}  # the current bake's option (bakes run one at a time, on the main thread)
_inside = threading.local()  # set in the pool's workers
_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0


def worker_count(threads: int | None = None) -> int:
    """How many threads a pass uses: ``threads`` (default: the current setting), 0 = all cores."""
    threads = _setting["threads"] if threads is None else int(threads)
    if threads < 0:
        raise ValueError(f"threads {threads} must be 0 (all cores) or more")
    return threads or os.cpu_count() or 1


@contextlib.contextmanager
def using(threads: int) -> Iterator[None]:
    """Run the passes inside the block on ``threads`` threads (0: all cores); the setting
    before it is restored after (a bake's steps hold it from their start to their end)."""
    worker_count(threads)  # validates
    before, _setting["threads"] = _setting["threads"], int(threads)
    try:
        yield
    finally:
        _setting["threads"] = before


class Cancelled(Exception):
    """Raised by :func:`checkpoint` in a chunk whose caller has stopped waiting for it."""


def _mark_worker() -> None:
    _inside.active = True


def _run(given_up: threading.Event, work: Callable[[T], R], item: T) -> R:
    """``work(item)`` on a worker, with ``given_up`` as the chunk's own stop (checkpoint)."""
    _inside.given_up = given_up
    try:
        return work(item)
    finally:
        _inside.given_up = None


def checkpoint() -> None:
    """Where a long chunk can stop: raises :class:`Cancelled` when the :func:`ordered`
    pass the running chunk belongs to was given up. Inline work (one thread, the main
    thread) never raises here: it is stopped by the signal itself."""
    given_up = getattr(_inside, "given_up", None)
    if given_up is not None and given_up.is_set():
        raise Cancelled


def _executor(workers: int) -> ThreadPoolExecutor:
    """One pool for the process, grown when more workers are asked for (never per pass:
    starting threads costs ~0.1 ms each)."""
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < workers:
            if _pool is not None:
                _pool.shutdown(wait=True)
            _pool = ThreadPoolExecutor(workers, thread_name_prefix="shading_models", initializer=_mark_worker)
            _pool_size = workers
        return _pool


def shutdown() -> None:
    """Stop the pool's threads (the extension's unregister)."""
    global _pool, _pool_size
    with _lock:
        if _pool is not None:
            _pool.shutdown(wait=True)
        _pool, _pool_size = None, 0


def chunk_slices(n: int, chunk: int) -> list[slice]:
    """``[0, n)`` cut into consecutive slices of ``chunk`` items (the last may be shorter)."""
    chunk = max(int(chunk), 1)
    return [slice(start, min(start + chunk, n)) for start in range(0, n, chunk)]


def serial() -> bool:
    """True when passes must run inline: one thread asked for, or already inside a worker."""
    return worker_count() == 1 or getattr(_inside, "active", False)


def map_chunks(work: Callable[[slice], R], n: int, chunk: int) -> list[R]:
    """``[work(s) for s in chunk_slices(n, chunk)]``, the chunks run on the pool; results in order."""
    slices = chunk_slices(n, chunk)
    if len(slices) <= 1 or serial():
        return [work(s) for s in slices]
    return list(ordered(work, slices))


def background(work: Callable[..., R], *args) -> Callable[[], R]:
    """``work(*args)`` started on the pool for a result wanted later: returns a function
    that waits for it (and raises what it raised). On one thread, or inside a worker, it
    runs when first asked for."""
    if serial():
        return functools.cache(lambda: work(*args))
    return _executor(worker_count()).submit(work, *args).result


def ordered(work: Callable[[T], R], items: Iterable[T], ahead: int | None = None) -> Iterator[R]:
    """``work(item)`` for each item on the pool, yielded in the items' order, with at most
    ``ahead`` (default: twice the workers) submitted and not yet taken, so memory stays
    bounded. Closing the iterator early cancels what has not started and waits for what
    has, so no worker still runs when the caller goes on (a cancelled bake)."""
    if serial():
        for item in items:
            yield work(item)
        return
    workers = worker_count()
    pool = _executor(workers)
    limit = max(ahead or 2 * workers, 1)
    pending: deque[Future] = deque()
    given_up = threading.Event()
    source = iter(items)
    try:
        for item in source:
            pending.append(pool.submit(_run, given_up, work, item))
            if len(pending) >= limit:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        given_up.set()  # chunks under way end at their next checkpoint
        for future in pending:
            future.cancel()
        for future in pending:
            if not future.cancelled():
                with contextlib.suppress(BaseException):
                    future.result()
