"""What a bake could have touched, captured so a test can prove it was left as it was.

``snapshot(folder)`` records every mesh's attributes (names, domains, types, bytes), the
active and render colour, every material slot's link and material, every image's
source, size, depth, colour space, file path, pixels and UDIM tiles (packed bytes), every
material's name and user count, and every file below ``folder`` with its bytes. Two snapshots compare with ``==``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import bpy
import numpy as np

from scenes import attribute_snapshot


def _pixels(image) -> str:
    if not image.has_data and image.source == "GENERATED":
        return "no data"
    buffer = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()


def _tiles(image) -> tuple:
    """A tiled image's tiles (Image.pixels reaches 1001 only): number, size and packed bytes."""
    if image.source != "TILED":
        return ()
    packed = {p.tile_number: hashlib.sha256(p.packed_file.data).hexdigest() for p in image.packed_files}
    return tuple((t.number, tuple(t.size), packed.get(t.number)) for t in image.tiles)


def _meshes() -> dict:
    out = {}
    for mesh in bpy.data.meshes:
        colors = mesh.color_attributes
        active = colors.active_color.name if colors.active_color is not None else None
        out[mesh.name] = (attribute_snapshot(mesh), active, colors.render_color_index, [m and m.name for m in mesh.materials])
    return out


def _objects() -> dict:
    return {obj.name: [(slot.link, slot.material and slot.material.name) for slot in obj.material_slots] for obj in bpy.data.objects}


def _images() -> dict:
    return {
        image.name: (
            image.source, tuple(image.size), image.is_float, image.colorspace_settings.name, image.filepath_raw,
            image.packed_file is not None, _pixels(image), _tiles(image),
        )
        for image in bpy.data.images
    }


def _files(folder: Path | None) -> dict:
    if folder is None:
        return {}
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


def snapshot(folder: Path | None = None) -> dict:
    return {
        "meshes": _meshes(),
        "objects": _objects(),
        "images": _images(),
        "materials": {m.name: m.users for m in bpy.data.materials},
        "files": _files(folder),
    }
