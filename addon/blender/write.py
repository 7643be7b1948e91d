"""Write results back into Blender: colour attributes and custom normals."""

from __future__ import annotations

import bpy
import numpy as np

from ..errors import BakeError
from ..shading.color import srgb_encode
from .scene import PREVIEW_TAG, is_preview_material

COLOR_TYPES = ("FLOAT_COLOR", "BYTE_COLOR")


def check_attribute_name(mesh, name: str) -> None:
    """Refuse names that would overwrite something that is not a colour attribute."""
    if not name.strip():
        raise BakeError("The colour attribute needs a name")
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


def write_color_attribute(mesh, name: str, domain: str, rgb: np.ndarray, color_type: str = "FLOAT_COLOR"):
    """Store linear RGB as a colour attribute and make it the active and render colour.

    An existing colour attribute of that name is replaced (re-created if its domain or
    type differ); nothing else on the mesh is touched. BYTE_COLOR is clamped to [0, 1]
    and stored sRGB-encoded, as Blender stores byte colours.

    All or nothing: a new attribute is filled under a temporary name and only then takes
    the place of the old one, so a failure leaves the mesh's attributes as they were.
    """
    if color_type not in COLOR_TYPES:
        raise ValueError(f"unknown colour type {color_type!r}")
    check_attribute_name(mesh, name)
    rgba = np.ones((len(rgb), 4), np.float32)
    rgba[:, :3] = srgb_encode(rgb) if color_type == "BYTE_COLOR" else rgb
    colors = mesh.color_attributes
    existing = colors.get(name)
    if existing is not None and existing.domain == domain and existing.data_type == color_type:
        store_colors(existing, rgba, color_type)
    else:
        staging = colors.new(_unused_name(mesh, name), color_type, domain)
        try:
            store_colors(staging, rgba, color_type)
        except BaseException:
            colors.remove(staging)
            raise
        staging_name = staging.name
        if existing is not None:
            colors.remove(existing)
        # Removing and adding attributes shifts indices and invalidates references: by name.
        colors[staging_name].name = name
    colors.active_color = colors[name]
    colors.render_color_index = list(colors.keys()).index(name)
    mesh.update()
    return colors[name]


def store_colors(attribute, rgba: np.ndarray, color_type: str) -> None:
    """Fill a colour attribute with (N, 4) RGBA: sRGB-encoded values for byte colours."""
    attribute.data.foreach_set("color_srgb" if color_type == "BYTE_COLOR" else "color", rgba.ravel())


def _unused_name(mesh, name: str) -> str:
    """A name no attribute of ``mesh`` has, for filling a new attribute before it replaces ``name``."""
    for index in range(1000):
        candidate = f"{name[:40]}.bake{index:03d}"
        if mesh.attributes.get(candidate) is None:
            return candidate
    raise BakeError(f"'{mesh.name}' has too many attributes named like '{name}'")


def set_custom_normals(mesh, normals: np.ndarray) -> None:
    """Set per-vertex custom normals (object space, unit), which Blender stores compressed."""
    mesh.normals_split_custom_set_from_vertices(np.ascontiguousarray(normals, np.float32))
    mesh.update()


PREVIEW_MATERIAL = "Shading Models Preview"


def preview_material(image=None, uv_map: str = ""):
    """The emission material that shows a bake as it is.

    Without ``image``: a Color Attribute node with no name, which reads the mesh's render
    colour attribute; every bake sets that to what it wrote, so one material shows
    whichever colour bake is current. With ``image``: that image through ``uv_map``
    (one material per image, "Shading Models Preview: <image>").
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
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    source.location, emission.location, output.location = (-400, 0), (-150, 0), (100, 0)
    links.new(source.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def show_preview(obj, material) -> None:
    """Show a bake through object-linked material slots.

    The mesh keeps its own materials (the coefficients live there): each slot is switched
    to link 'OBJECT' with the preview material, which the bake's reader looks through.
    Switching the slots back to 'DATA' shows the mesh's materials again.
    """
    if not obj.material_slots:
        obj.data.materials.append(None)
    for slot in obj.material_slots:
        slot.link = "OBJECT"
        slot.material = material
