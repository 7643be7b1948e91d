"""Files built as artists build them: a character in a library, linked into a shot as a
library override; materials on object-linked slots. Each is saved to disk, so a test
reopens it (in this process or a fresh one, ``fresh.py``) as the artist would."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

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
    # As File → Link leaves it, the linked collection in the scene: Blender 5.3 makes no
    # override of a linked collection that is not instantiated (override_hierarchy_create
    # returns None), 4.5 and 5.0 make one either way.
    scene.collection.children.link(target.collections[0])
    made = target.collections[0].override_hierarchy_create(scene, bpy.context.view_layer, do_fully_editable=True)
    assert made is not None, "Blender made no library override of 'Character'"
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


def head_with_object_linked_slots(path: Path) -> Path:
    """``path``: 'Head', a sphere whose faces use four slots in bands, as a character's
    head does: 'Skin' (on the mesh), 'Body' and 'Eyes' (object-only materials: slots
    linked to the object, the mesh's material under them 'Skin'), 'Teeth' (on the mesh);
    and a material 'Spare' no slot uses (it has a fake user). A sun, a camera."""
    empty_file()
    head = scenes.uv_sphere("Head", segments=16, rings=8)
    skin, teeth = (scenes.material(name, kd=0.6) for name in ("Skin", "Teeth"))
    for material in (skin, skin, skin, teeth):
        head.data.materials.append(material)
    for index, name in ((1, "Body"), (2, "Eyes")):
        head.material_slots[index].link = "OBJECT"
        head.material_slots[index].material = scenes.material(name, kd=0.6)
    scenes.material("Spare").use_fake_user = True
    bands = np.empty(len(head.data.polygons), np.int32)
    head.data.polygons.foreach_get("index", bands)
    head.data.polygons.foreach_set("material_index", (bands * 4 // len(bands)).astype(np.int32))
    scenes.sun((0.3, -0.4, 1.0))
    scenes.camera()
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


# What an artist does to the slots of 'Head' (the active object), as code a fresh process runs too.
SLOT_EDITS = {
    "delete the Body slot": "head.active_material_index = 1\nbpy.ops.object.material_slot_remove()\n",
    "move the Eyes slot up": "head.active_material_index = 2\nbpy.ops.object.material_slot_move(direction='UP')\n",
    "add a slot and move it first": (
        "head.active_material_index = 3\nbpy.ops.object.material_slot_add()\n"
        "head.material_slots[head.active_material_index].material = bpy.data.materials['Spare']\n"
        "for _ in range(len(head.material_slots)):\n    bpy.ops.object.material_slot_move(direction='UP')\n"
    ),
}

# Each face's material as rendered, each slot's (link, material) and the materials a
# reopened file keeps, of 'Head' in the open file: the same code here and in a fresh process.
SHOWN = """
def shown(head):
    faces = np.empty(len(head.data.polygons), np.int32)
    head.data.polygons.foreach_get("material_index", faces)
    slots = head.material_slots
    names = [slot.material.name if slot.material else None for slot in slots]
    return {
        "faces": [names[min(i, len(names) - 1)] for i in faces.tolist()],
        "slots": [[slot.link, slot.material.name if slot.material else None] for slot in slots],
    }
"""


def select_head():
    head = bpy.data.objects["Head"]
    scenes.select_only(head)
    return head


# Everything an operator could touch, in the open file: each attribute of each mesh (raw
# values of every type), the active and render colour, each image (source, size, depth,
# colour space, path, packed bytes, pixels) and each file under ``values["folder"]``, as
# "kind:owner:name" → a digest. The same code here and in a fresh process.
EVERYTHING = """
import hashlib
from pathlib import Path
WIDTHS = {"FLOAT_VECTOR": 3, "FLOAT_COLOR": 4, "BYTE_COLOR": 4, "FLOAT2": 2, "INT32_2D": 2, "INT16_2D": 2,
          "QUATERNION": 4, "FLOAT4X4": 16}
def digest(data):
    return hashlib.sha256(data).hexdigest()[:16]
def attribute_digest(attribute):
    kind = attribute.data_type
    if kind == "STRING":
        return digest("".join(item.value for item in attribute.data).encode())
    prop = {"FLOAT_COLOR": "color", "BYTE_COLOR": "color_srgb", "FLOAT_VECTOR": "vector", "FLOAT2": "vector"}.get(kind, "value")
    dtype = bool if kind == "BOOLEAN" else (np.int32 if kind.startswith("INT") else np.float32)
    buffer = np.empty(len(attribute.data) * WIDTHS.get(kind, 1), dtype)
    attribute.data.foreach_get(prop, buffer)
    return f"{attribute.domain} {kind} " + digest(buffer.tobytes())
def everything():
    out = {}
    for mesh in bpy.data.meshes:
        for attribute in mesh.attributes:
            out[f"attribute:{mesh.name}:{attribute.name}"] = attribute_digest(attribute)
        colors = mesh.color_attributes
        out[f"colour:{mesh.name}:active"] = colors.active_color.name if colors.active_color else None
        out[f"colour:{mesh.name}:render"] = colors.render_color_index
    for image in bpy.data.images:
        pixels = np.empty(len(image.pixels), np.float32) if image.has_data or image.source != "GENERATED" else None
        if pixels is not None:
            image.pixels.foreach_get(pixels)
        packed = digest(image.packed_file.data) if image.packed_file else None
        out[f"image:{image.name}:"] = (image.source, tuple(image.size), image.is_float, image.colorspace_settings.name,
                                       image.filepath_raw, packed, digest(pixels.tobytes()) if pixels is not None else None)
    folder = Path(values["folder"])
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.suffix not in (".blend", ".blend1"):
            out[f"file:{path.relative_to(folder)}:"] = digest(path.read_bytes())
    return out
"""
