"""Files built as artists build them: a character in a library, linked into a shot as a
library override; materials on object-linked slots. Each is saved to disk, so a test
reopens it (in this process or a fresh one, ``fresh.py``) as the artist would."""

from __future__ import annotations

from pathlib import Path

import bpy

import scenes


def empty_file() -> None:
    """An empty scene, the add-on still enabled (conftest's ``clean_scene``)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)


def character_library(path: Path) -> Path:
    """``path``: a collection 'Character' holding 'Body' (a smooth UV sphere, UVs, material 'Skin')."""
    empty_file()
    character = bpy.data.collections.new("Character")
    bpy.context.scene.collection.children.link(character)
    body = scenes.uv_sphere("Body", segments=16, rings=8)
    for collection in body.users_collection:
        collection.objects.unlink(body)
    character.objects.link(body)
    body.data.materials.append(scenes.material("Skin", ka=0.1, kd=0.7, ks=0.3, diffuse_color=(0.8, 0.6, 0.5)))
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def override_shot(path: Path, library: Path, *, editable_mesh: bool = True, editable_material: bool = False) -> Path:
    """``path``: a shot linking the library's 'Character' as a library override (Object →
    Library Override → Make, then the mesh made an editable override too), under a sun,
    with a camera. Returns ``path``; the shot is the open file afterwards."""
    empty_file()
    with bpy.data.libraries.load(str(library), link=True) as (_source, target):
        target.collections = ["Character"]
    scene = bpy.context.scene
    target.collections[0].override_hierarchy_create(scene, bpy.context.view_layer, do_fully_editable=True)
    body = next(o for o in bpy.data.objects if o.name == "Body" and o.library is None)
    if editable_mesh:
        body.data = body.data.override_create(remap_local_usages=True)
    if editable_material:
        body.data.materials[0].override_create(remap_local_usages=True)
    scenes.sun((0.3, -0.4, 1.0))
    scenes.camera()
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def local_object(name: str):
    """The local object (an override or the artist's own) of that name, not the linked one."""
    return next(o for o in bpy.data.objects if o.name == name and o.library is None)
