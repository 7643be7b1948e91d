"""Write results back into Blender: colour attributes and custom normals (the preview material: ``preview_slots``)."""

from __future__ import annotations

import bpy
import numpy as np

from ..errors import BakeError
from ..shading.color import opaque_rgba, srgb_encode

# The targets show a bake through these (the preview material on the object's slots): re-exported.
from .preview_slots import preview_material as preview_material
from .preview_slots import preview_problem as preview_problem
from .preview_slots import show_preview as show_preview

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


def mesh_sharers(obj) -> list[str]:
    """The other objects whose mesh is ``obj``'s (Alt+D duplicates, linked data): an attribute
    written to the mesh shows on them too."""
    mesh = obj.data
    if mesh is None or mesh.users <= 1:  # the common case, without a look at every object
        return []
    return sorted(other.name for other in bpy.data.objects if other.data == mesh and other != obj)


def shared_mesh_note(obj, sharers: list[str], attributes: list[str]) -> str:
    """What a bake of ``obj`` into ``attributes`` does to the objects in ``sharers``."""
    names = ", ".join(f"'{name}'" for name in sharers)
    written = ", ".join(f"'{name}'" for name in attributes)
    they = "it shows" if len(sharers) == 1 else "they show"
    is_ = "is" if len(attributes) == 1 else "are"
    return (
        f"'{obj.name}' shares its mesh '{obj.data.name}' with {names}: {written} {is_} written to the mesh, so {they} "
        f"the lighting of '{obj.name}' too (Object → Relations → Make Single User gives each its own)"
    )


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
    """Set per-vertex custom normals (object space, unit), which Blender stores compressed.

    Blender's setter also adds a ``sharp_edge`` attribute, all False, to a mesh that had
    none (measured, bpy 4.5.17 and 5.0.1; an existing one is kept as it was): it is
    removed again, so the mesh's other attributes stay as they were (no sharp edges either
    way: the normals are the same, measured to the bit)."""
    had_sharp_edges = mesh.attributes.get("sharp_edge") is not None
    mesh.normals_split_custom_set_from_vertices(np.ascontiguousarray(normals, np.float32))
    added = mesh.attributes.get("sharp_edge") if not had_sharp_edges else None
    if added is not None and added.domain == "EDGE" and added.data_type == "BOOLEAN":
        sharp = np.empty(len(added.data), bool)
        added.data.foreach_get("value", sharp)
        if not sharp.any():
            mesh.attributes.remove(added)
    mesh.update()
