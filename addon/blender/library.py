"""Which IDs a bake may write into: neither linked data nor library overrides, which would not keep it.

Measured (bpy 5.0.1 and 4.5.17): a colour attribute and custom normals written on an
editable library-override mesh, and the Shading Models settings of an override material,
are gone once the file is saved and reopened (Blender stores an override as property
changes of the linked ID, and neither geometry nor an add-on's settings are among them);
Blender's own material colour was kept. Object → Relations → Make Local turns an
override into a local ID, which keeps them.
"""

from __future__ import annotations

MAKE_LOCAL = "Object → Relations → Make Local → Selected Objects and Data"
MAKE_MATERIALS_LOCAL = "Object → Relations → Make Local → Selected Objects, Data and Materials"


def library_problem(id_, what: str, remedy: str = "") -> str | None:
    """Why what an operator writes into ``id_`` would not be kept, or None. ``what`` names
    it as a message starts ("'Body'", "The image 'Bake'"); ``remedy`` says what to do
    (default: make it local, :data:`MAKE_LOCAL`)."""
    if id_ is None:
        return None
    remedy = remedy or f"make it local first ({MAKE_LOCAL})"
    if id_.library is not None:
        return f"{what} is linked from a library and cannot be written to: {remedy}"
    if id_.override_library is not None:
        return (
            f"{what} is a library override, on which Blender does not save what this writes (it would be gone when "
            f"the file is reopened): {remedy}"
        )
    return None


def unwritable(obj) -> str | None:
    """Why a bake cannot write into ``obj``'s mesh (a colour attribute, custom normals), or None."""
    if obj.library is not None:
        return library_problem(obj, f"'{obj.name}'")
    if obj.data is None:
        return None
    return library_problem(obj.data, f"The mesh '{obj.data.name}' of '{obj.name}'")
