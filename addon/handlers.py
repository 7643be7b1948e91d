"""Application handlers: before a .blend is saved, pack the bakes no file holds."""

from __future__ import annotations

import bpy

from .blender.images import pack_unsaved


@bpy.app.handlers.persistent
def pack_bakes_before_saving(*_args) -> None:
    pack_unsaved()


def register() -> None:
    if pack_bakes_before_saving not in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.append(pack_bakes_before_saving)


def unregister() -> None:
    if pack_bakes_before_saving in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(pack_bakes_before_saving)
