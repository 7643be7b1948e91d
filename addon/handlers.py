"""Application handlers: before a .blend is saved, pack the bakes no file holds; after a
file is loaded, forget the rasterised UV layouts of the last file's meshes."""

from __future__ import annotations

import bpy

from .blender.images import pack_unsaved
from .shading import parallel, raster_cache


@bpy.app.handlers.persistent
def pack_bakes_before_saving(*_args) -> None:
    pack_unsaved()


@bpy.app.handlers.persistent
def clear_raster_cache(*_args) -> None:
    raster_cache.clear()


HANDLERS = ((bpy.app.handlers.save_pre, pack_bakes_before_saving), (bpy.app.handlers.load_post, clear_raster_cache))


def register() -> None:
    for handlers, handler in HANDLERS:
        if handler not in handlers:
            handlers.append(handler)


def unregister() -> None:
    for handlers, handler in HANDLERS:
        if handler in handlers:
            handlers.remove(handler)
    raster_cache.clear()
    parallel.shutdown()
