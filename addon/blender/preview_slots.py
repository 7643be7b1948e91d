"""The bake preview material on an object's slots, and taking it off again.

The mesh keeps its own materials (the coefficients live there): each slot is switched to
link 'OBJECT' with a preview material, which the bake's reader looks through
(``scene.preview_origin``). What the slot showed before (its link, its object-level
material) is carried by the preview material itself, not by the slot's index: the base
material stands for the common slot (linked to the mesh, no object material), and every
other kind of slot gets a copy of the base that holds its own (an ID reference, which
also keeps an object-only material alive). Blender moves a slot's material with the
slot when slots are deleted, moved or added, so whatever the artist does to the slots
under the preview, *Remove Preview Material* gives each remaining slot back what it
showed; an object material whose slot was deleted meanwhile is kept by a fake user and
said (measured before: with the stash by index, deleting the first of two object-linked
slots gave the body the eyes' material and dropped the body's on save).
"""

from __future__ import annotations

import bpy

from .library import MAKE_LOCAL, library_problem
from .scene import PREVIEW_LINK, PREVIEW_OWN, PREVIEW_STASH, PREVIEW_TAG, is_preview_material, preview_origin

PREVIEW_MATERIAL = "Shading Models Preview"
PREVIEW_BASE = "shading_models_base"  # a copy's base preview material (ID reference)
PREVIEW_IMAGE = "shading_models_image"  # a base's image (ID reference; absent: the colour attribute)
PREVIEW_UV = "shading_models_uv_map"  # a base's UV map


def preview_material(image=None, uv_map: str = ""):
    """The unlit material that shows a bake as it is.

    Without ``image``: a Color Attribute node with no name, which reads the mesh's render
    colour attribute; every bake sets that to what it wrote, so one material shows
    whichever colour bake is current. With ``image``: that image through ``uv_map``
    (one material per image, "Shading Models Preview: <image>").

    The colour is linked straight into the output's Surface. Blender renders that as an
    Emission of strength 1 (EEVEE's ``ntree_shader_implicit_closure_cast`` and Cycles'
    ``ShaderGraph::connect`` insert the node), and Blender's glTF exporter reads it as
    unlit (``detect_shadeless_material``: a colour socket into the output), so with its
    defaults the bake is COLOR_0 (or the base colour texture) of a KHR_materials_unlit
    material. An explicit Emission node would be lit PBR to the exporter, which then
    leaves the colour attribute out of COLOR_0 (docs/engines.md).
    """
    name = PREVIEW_MATERIAL if image is None else f"{PREVIEW_MATERIAL}: {image.name}"
    material = bpy.data.materials.get(name)
    if material is None or material.library is not None or material.override_library is not None \
            or not is_preview_material(material) or PREVIEW_BASE in material:
        material = bpy.data.materials.new(name)
        material[PREVIEW_TAG] = True
    if image is not None:
        material[PREVIEW_IMAGE] = image
    material[PREVIEW_UV] = uv_map
    _build_nodes(material, image, uv_map)
    return material


def _build_nodes(material, image, uv_map: str) -> None:
    """The preview's nodes (see :func:`preview_material`), replacing what the tree held."""
    if material.node_tree is None:  # Blender 4.5 makes new materials without nodes
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    if image is None:
        source = nodes.new("ShaderNodeVertexColor")
        source.layer_name = ""
    else:
        source = nodes.new("ShaderNodeTexImage")
        source.image = image
        source.interpolation = "Closest"  # show texels as baked, not blurred
        mapping = nodes.new("ShaderNodeUVMap")
        mapping.uv_map = uv_map
        mapping.location = (-650, 0)
        links.new(mapping.outputs["UV"], source.inputs["Vector"])
    output = nodes.new("ShaderNodeOutputMaterial")
    source.location, output.location = (-300, 0), (0, 0)
    links.new(source.outputs["Color"], output.inputs["Surface"])


def slot_preview(base, link: str, own):
    """The preview material for a slot that showed ``own`` (its object-level material, or
    None) with ``link``: ``base`` itself for a plain mesh-linked slot, else the copy of
    ``base`` that carries them (made once, its nodes rebuilt as the base's)."""
    if link == "DATA" and own is None:
        return base
    for material in bpy.data.materials:
        if is_preview_material(material) and material.get(PREVIEW_BASE) == base and \
                material.get(PREVIEW_LINK) == link and material.get(PREVIEW_OWN) == own:
            break
    else:
        material = base.copy()
        shown = own.name if own is not None else "no material"
        material.name = f"{base.name} ({shown})" if link == "OBJECT" else f"{base.name} (mesh slot over {shown})"
        material[PREVIEW_BASE], material[PREVIEW_LINK] = base, link
        if own is not None:
            material[PREVIEW_OWN] = own
    _build_nodes(material, base.get(PREVIEW_IMAGE), base.get(PREVIEW_UV, ""))
    return material


def preview_problem(obj) -> str | None:
    """Why ``obj``'s slots cannot show the preview, or None: a linked object's slots are
    read-only (Blender lets a script switch a slot's link there, then refuses its material:
    measured on bpy 5.0.1), and an object without slots gets one on its mesh, which must then
    be writable. A library override object's slots take it, and keep it when saved."""
    remedy = f"bake without Preview Material, or make it local first ({MAKE_LOCAL})"
    if obj.library is not None:
        return library_problem(obj, f"'{obj.name}'", remedy)
    if not obj.material_slots and obj.data is not None:
        return library_problem(obj.data, f"The mesh '{obj.data.name}' of '{obj.name}', which has no material slot "
                                         "for the preview,", remedy)
    return None


def show_preview(obj, base) -> None:
    """Show a bake through ``obj``'s slots, linked to the object, with ``base`` (a
    :func:`preview_material`) or its copy for each slot (:func:`slot_preview`). A slot
    already showing a preview keeps what it showed before that one. If a slot refuses it,
    every slot is given back what it showed and the error raised."""
    before = [(slot.link, _object_material(slot)) for slot in obj.material_slots]
    try:
        _show_preview(obj, base)
    except BaseException:
        if not before and obj.material_slots:  # the slot it added
            obj.data.materials.pop()
        for slot, (link, material) in zip(obj.material_slots, before, strict=False):
            slot.link = "OBJECT"
            slot.material = material
            slot.link = link
        raise


def _object_material(slot):
    """The slot's object-level material, whatever it is linked to (the link put back)."""
    link = slot.link
    slot.link = "OBJECT"
    material = slot.material
    slot.link = link
    return material


def _show_preview(obj, base) -> None:
    stash = obj.get(PREVIEW_STASH)
    added = bool(stash.get("added")) if stash is not None else not obj.material_slots
    if not obj.material_slots:
        obj.data.materials.append(None)
    own_materials = []
    for index, slot in enumerate(obj.material_slots):
        link = slot.link
        slot.link = "OBJECT"  # the object-level material, also of a slot linked to the mesh
        current = slot.material
        origin = preview_origin(obj, index, current) if is_preview_material(current) else (link, current)
        if origin[1] is not None:
            own_materials.append(origin[1])
        slot.material = slot_preview(base, *origin)
    kept = list(stash["own"].values()) if stash is not None and "own" in stash else []
    own = {str(i): m for i, m in enumerate(dict.fromkeys(kept + own_materials))}
    obj[PREVIEW_STASH] = {"added": int(added), "own": own}  # by number, not slot: see the module doc


def shows_preview(obj) -> bool:
    """True when a slot of ``obj`` shows a preview material (or the object has a stash:
    Blender keeps no custom property on a library-override object, so the slots decide)."""
    if PREVIEW_STASH in obj:
        return True
    for slot in obj.material_slots:
        if slot.link == "OBJECT" and is_preview_material(slot.material):
            return True
    return False


def remove_preview(obj) -> tuple[bool, list[str]]:
    """Put back what each slot showed before :func:`show_preview`; (False, []) when nothing
    showed the preview, else (True, warnings).

    Only a slot whose object-level material is still a preview is changed: a slot the
    user re-assigned since, or added, is left as the user made it. Every assignment is
    made with the slot linked to the object, so the mesh's own materials are never
    written. A copy of the preview that no slot shows any more is removed (it held its
    slot's material); an object material put aside whose slot is gone is kept with a fake user,
    and said, rather than dropped when the file is saved.
    """
    if not shows_preview(obj):
        return False, []
    stash = obj.get(PREVIEW_STASH)
    put_aside = list(stash["own"].values()) if stash is not None and "own" in stash else []
    for index, slot in enumerate(obj.material_slots):
        now = slot.link
        slot.link = "OBJECT"
        material = slot.material
        if is_preview_material(material):
            now, own = preview_origin(obj, index, material)
            if own is not None:
                put_aside.append(own)
            slot.material = own
        slot.link = now
    if stash is not None:
        if stash.get("added") and len(obj.data.materials) == 1 and obj.data.materials[0] is None:
            obj.data.materials.clear()
        del obj[PREVIEW_STASH]
    for material in [m for m in bpy.data.materials if PREVIEW_BASE in m and not m.users]:
        bpy.data.materials.remove(material)  # a copy no slot shows: it would hold its slot's material alive unseen
    warnings = []
    for material in dict.fromkeys(put_aside):
        if not material.users:
            material.use_fake_user = True
            warnings.append(
                f"'{material.name}' was the object material of a slot of '{obj.name}' deleted under the preview: kept "
                "with a fake user so that saving does not drop it (assign it again, or clear its fake user)"
            )
    return True, warnings
