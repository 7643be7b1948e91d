"""A bounded cache of rasterised UV layouts, so a repeated bake of an unchanged mesh skips
the rasteriser (its texels, triangles and barycentric weights are those of the first bake).

The key is a hash of everything the raster depends on: the UV coordinates of every
triangle in the order the shader numbers them (so the topology and the UV map both enter),
the image size and the chunk size. A changed vertex, corner, UV or resolution is a new key;
nothing is ever served stale. Entries are evicted oldest first once their texel arrays
exceed :data:`MAX_BYTES`; a layout larger than that is never stored. The add-on clears the
cache when a file is loaded and when it is unregistered (``addon/handlers.py``).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import parallel
from .raster import CANDIDATES, TexelSamples, UVRaster

MAX_BYTES = 512 << 20  # a 1024² layout is ~40 MB; a 4096² one (~640 MB) is not kept
LAYOUT_TEXEL_BYTES = 40  # a layout's bytes a covered texel: texel and triangle (int64), 3 float64 weights


@dataclass(frozen=True, eq=False)
class RasterLayout:
    """A UV layout's covered texels in chunks, and what the raster counted."""

    chunks: tuple[TexelSamples, ...]
    degenerate: int

    @property
    def nbytes(self) -> int:
        return sum(c.texel.nbytes + c.triangle.nbytes + c.bary.nbytes for c in self.chunks)


_lock = threading.Lock()
_entries: OrderedDict[bytes, RasterLayout] = OrderedDict()
_shapes: dict[bytes, tuple] = {}  # each entry's layout_shape: a key can only match an entry of its shape
stats = {"hits": 0, "misses": 0}


def layout_shape(uv: np.ndarray, width: int, height: int, candidates: int = CANDIDATES) -> tuple:
    """What :func:`layout_key` hashes besides the UVs' values: their shape, size, chunking."""
    return (*np.shape(uv), int(width), int(height), int(candidates))


def layout_key(uv: np.ndarray, width: int, height: int, candidates: int = CANDIDATES) -> bytes:
    """The hash of a layout: UV triangles (their float64 bytes and shape), size, chunking.
    SHA-256, which OpenSSL computes with the CPU's own instructions: 6.1 against 11.7 ms for
    blake2b over the bench sphere's 9.4 MB of UV triangles."""
    uv = np.ascontiguousarray(uv, np.float64)
    digest = hashlib.sha256(uv.data)
    digest.update(np.array(layout_shape(uv, width, height, candidates), np.int64).tobytes())
    return digest.digest()


def lookup(key: bytes) -> RasterLayout | None:
    with _lock:
        layout = _entries.get(key)
        if layout is None:
            stats["misses"] += 1
            return None
        _entries.move_to_end(key)
        stats["hits"] += 1
        return layout


def store(key: bytes, layout: RasterLayout, shape: tuple) -> None:
    """Keep ``layout`` (of :func:`layout_shape` ``shape``) unless it alone exceeds the bound;
    evict the oldest to make room."""
    size = layout.nbytes
    if size > MAX_BYTES:
        return
    for chunk in layout.chunks:  # shared by later bakes: nobody may write into them
        for array in (chunk.texel, chunk.triangle, chunk.bary):
            array.flags.writeable = False
    with _lock:
        _entries[key] = layout
        _shapes[key] = tuple(shape)
        _entries.move_to_end(key)
        while sum(e.nbytes for e in _entries.values()) > MAX_BYTES:
            oldest, _ = _entries.popitem(last=False)
            del _shapes[oldest]


def clear() -> None:
    with _lock:
        _entries.clear()
        _shapes.clear()
        stats["hits"] = stats["misses"] = 0


def cached_bytes() -> int:
    with _lock:
        return sum(e.nbytes for e in _entries.values())


def entries() -> int:
    with _lock:
        return len(_entries)


def raster_on_pool(uv: np.ndarray, width: int, height: int) -> Callable[[], tuple]:
    """:func:`raster_for` begun for a caller with other work meanwhile: returns the function
    that waits for its result. When no entry could match, the raster's set-up begins on the
    pool at once, a piece of triangles a job (:meth:`UVRaster.begin`: both cores, where one
    job for all of it kept one), before its key's hash, wanted only when the layout is
    stored. When one could, a job on the pool hashes the key and looks it up (a hit needs
    no raster)."""
    with _lock:
        possible = layout_shape(uv, width, height) in _shapes.values()
    if possible:
        return parallel.background(raster_for, uv, width, height)
    hashed: list[Callable[[], bytes]] = []
    raster, layout, key = raster_for(uv, width, height, lambda: hashed[0]())
    if raster is not None:
        raster.begin()
    hashed.append(parallel.background(layout_key, uv, width, height))
    return lambda: (raster, layout, key)


def raster_for(uv: np.ndarray, width: int, height: int, key: Callable[[], bytes] | None = None,
               ) -> tuple[UVRaster | None, RasterLayout | None, Callable[[], bytes]]:
    """The cached layout of ``uv`` at ``width × height`` if there is one (then no raster is
    built), else a new :class:`UVRaster` to rasterise it; and a function giving the key to
    store it under (``key``: one that gives :func:`layout_key` of these, begun earlier).

    When no entry has these UVs' shape and this size, none can match: the raster starts at
    once and the key is hashed meanwhile on the pool (hashlib lets go of the GIL), off the
    path of a cold bake (the bench sphere: 9.4 MB of UVs, ~6 ms). Called on
    a worker, give ``key`` begun from the calling thread: a worker's own background work
    runs inline when first asked for, at the end of the bake."""
    shape = layout_shape(uv, width, height)
    with _lock:
        possible = shape in _shapes.values()
        if not possible:
            stats["misses"] += 1
    if not possible:
        return UVRaster(uv, width, height), None, key or parallel.background(layout_key, uv, width, height)
    key = key() if key is not None else layout_key(uv, width, height)
    layout = lookup(key)
    if layout is not None:
        return None, layout, lambda: key
    return UVRaster(uv, width, height), None, lambda: key
