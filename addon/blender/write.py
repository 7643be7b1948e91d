"""Write results back into Blender: colour attributes and custom normals."""

from __future__ import annotations

import bpy
import numpy as np

from ..errors import BakeError
from ..shading.color import opaque_rgba, srgb_encode
from .scene import PREVIEW_STASH, PREVIEW_TAG, is_preview_material

COLOR_TYPES = ("FLOAT_COLOR", "BYTE_COLOR")
MAX_NAME_BYTES = 67  # Blender's attribute names: 68 bytes with the terminating NUL


def check_attribute_name(mesh, name: str) -> None:
    """Refuse names that would overwrite something that is not a colour attribute."""
    if not name.strip():
        raise BakeError("The colour attribute needs a name")
    if "\0" in name:
        raise BakeError("A colour attribute's name cannot contain a NUL character")
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        raise BakeError(
            f"'{name[:20]}…' is {len(name.encode('utf-8'))} bytes long: Blender's attribute names hold "
            f"{MAX_NAME_BYTES} bytes at most (UTF-8); choose a shorter name"
        )
    if name.startswith("."):
        raise BakeError(f"'{name}': names starting with '.' are Blender's internal attributes")
    existing = mesh.attributes.get(name)
    if existing is not None and mesh.color_attributes.get(name) is None:
        raise BakeError(
            f"'{name}' is already a {existing.data_type} attribute on the {existing.domain} domain of "
            f"'{mesh.name}', not a colour attribute; choose another name"
        )
    if existing is None and name in mesh.uv_layers:
        raise BakeError(f"'{name}' is a UV map of '{mesh.name}'; choose another name")


class StagedAttribute:
    """A colour attribute filled under a temporary name, waiting to replace ``name``.

    ``commit()`` removes the old attribute of that name (if any), gives the new one the
    name and makes it the active and render colour; ``discard()`` removes the new one.
    Until then the mesh's own attributes are untouched, so a bake of several objects can
    stage them all and commit only when every one is ready.
    """

    def __init__(self, mesh, name: str, domain: str, rgb: np.ndarray, color_type: str = "FLOAT_COLOR"):
        if color_type not in COLOR_TYPES:
            raise ValueError(f"unknown colour type {color_type!r}")
        check_attribute_name(mesh, name)
        rgba = opaque_rgba(srgb_encode(rgb) if color_type == "BYTE_COLOR" else rgb)
        self.mesh, self.name = mesh, name
        staging = mesh.color_attributes.new(_unused_name(mesh), color_type, domain)
        self.staging = staging.name
        try:
            store_colors(staging, rgba, color_type)
        except BaseException:
            self.discard()
            raise

    def discard(self) -> None:
        colors = self.mesh.color_attributes
        if colors.get(self.staging) is not None:
            colors.remove(colors[self.staging])

    def commit(self):
        colors = self.mesh.color_attributes
        existing = colors.get(self.name)
        if existing is not None:
            colors.remove(existing)
        # Removing and adding attributes shifts indices and invalidates references: by name.
        colors[self.staging].name = self.name
        colors.active_color = colors[self.name]
        colors.render_color_index = list(colors.keys()).index(self.name)
        self.mesh.update()
        return colors[self.name]


def store_colors(attribute, rgba: np.ndarray, color_type: str) -> None:
    """Fill a colour attribute with (N, 4) RGBA: sRGB-encoded values for byte colours."""
    attribute.data.foreach_set("color_srgb" if color_type == "BYTE_COLOR" else "color", rgba.ravel())


def _unused_name(mesh) -> str:
    """A name no attribute of ``mesh`` has, for filling a new attribute before it replaces another."""
    for index in range(1000):
        candidate = f"shading_models_staging_{index:03d}"
        if mesh.attributes.get(candidate) is None:
            return candidate
    raise BakeError(f"'{mesh.name}' has 1000 staging attributes left by earlier bakes: remove them")


def set_custom_normals(mesh, normals: np.ndarray) -> None:
    """Set per-vertex custom normals (object space, unit), which Blender stores compressed."""
    mesh.normals_split_custom_set_from_vertices(np.ascontiguousarray(normals, np.float32))
    mesh.update()


PREVIEW_MATERIAL = "Shading Models Preview"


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
    if material is None or material.library is not None or not is_preview_material(material):
        material = bpy.data.materials.new(name)
        material[PREVIEW_TAG] = True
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
    return material


def show_preview(obj, material) -> None:
    """Show a bake through object-linked material slots.

    The mesh keeps its own materials (the coefficients live there): each slot is switched
    to link 'OBJECT' with the preview material, which the bake's reader looks through.
    What each slot showed before (its link, and an object-linked material of the user's,
    kept alive by a reference) is stashed on the object, so :func:`remove_preview` gives
    back exactly what was there.
    """
    if obj.get(PREVIEW_STASH) is None:
        stash = {"links": ",".join(slot.link for slot in obj.material_slots), "added": int(not obj.material_slots)}
        for index, slot in enumerate(obj.material_slots):
            if slot.link == "OBJECT" and slot.material is not None and not is_preview_material(slot.material):
                stash[str(index)] = slot.material
        obj[PREVIEW_STASH] = stash
    if not obj.material_slots:
        obj.data.materials.append(None)
    for slot in obj.material_slots:
        slot.link = "OBJECT"
        slot.material = material


def remove_preview(obj) -> bool:
    """Put back what the slots showed before :func:`show_preview`; False when there was no preview.

    Only a slot whose object-level material is still the preview is changed: a slot the
    user re-linked or re-assigned since, or added, is left as the user made it. Every
    assignment is made with the slot linked to the object, so the mesh's own materials
    are never written.
    """
    stash = obj.get(PREVIEW_STASH)
    if stash is None:
        return False
    links = [link for link in stash["links"].split(",") if link]
    for index, slot in enumerate(obj.material_slots[: len(links)]):
        now = slot.link
        slot.link = "OBJECT"
        if is_preview_material(slot.material):
            slot.material = stash.get(str(index))  # the user's own object material, or none
            now = links[index]
        slot.link = now
    if stash.get("added") and len(obj.data.materials) == 1 and obj.data.materials[0] is None:
        obj.data.materials.clear()
    del obj[PREVIEW_STASH]
    return True
