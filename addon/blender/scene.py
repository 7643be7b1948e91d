"""Read Blender data into the core's arrays: meshes, materials, lights and the camera.

Every bulk read goes through ``foreach_get`` into a preallocated numpy buffer; nothing
here loops over vertices, corners or faces in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import BakeError
from ..shading.materials import Material, Materials
from ..shading.mesh import MeshArrays
from ..shading.vectors import cm_matvec, normalize
from .textures import diffuse_source


def _floats(collection, prop: str, count: int, width: int) -> np.ndarray:
    buffer = np.empty(count * width, np.float32)
    collection.foreach_get(prop, buffer)
    return buffer.reshape(count, width) if width > 1 else buffer


def _ints(collection, prop: str, count: int) -> np.ndarray:
    buffer = np.empty(count, np.int32)
    collection.foreach_get(prop, buffer)
    return buffer


def world_matrix(obj) -> np.ndarray:
    return np.array(obj.matrix_world, np.float64)


def _keeps_axes(matrix: np.ndarray) -> bool:
    """True when ``M3`` is the identity (a translation at most): the common case of an object
    whose rotation and scale were applied, whose product would only copy."""
    return bool(np.array_equal(matrix[:3, :3], np.eye(3)))


def to_world(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``P = M·p`` for (N, 3) points, as a (N, 3) view of a channel-major result."""
    if _keeps_axes(matrix):  # the product would give the same numbers: a transposing copy (1M: 3 ms against 9)
        world = np.array(np.asarray(points).T, dtype=np.float64, order="C")  # a copy always: it is added to next
    else:
        world = cm_matvec(matrix[:3, :3], points.T)  # float32 in, float64 out, block by block
    world += matrix[:3, 3:4]
    return world.T


def normals_to_world(normals: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``N = normalize(M3⁻ᵀ·n)`` for (N, 3) normals, as a (N, 3) view of a channel-major
    result, a block of columns at a time: each block's product, lengths and quotients stay
    in cache (1M float32 normals, numpy alone: 14 ms against 28 ms for one product and
    three passes over the whole, 11 runs, medians). Where ``M3`` is the identity the product
    would copy: each block is only converted (1M: 11 ms against 15, the same numbers)."""
    columns = np.asarray(normals).reshape(-1, 3).T
    inverse_t = None if _keeps_axes(matrix) else np.linalg.inv(matrix[:3, :3]).T
    world = np.empty(columns.shape)
    for start in range(0, columns.shape[1], NORMAL_BLOCK):
        part = slice(start, start + NORMAL_BLOCK)
        if inverse_t is None:
            block = np.ascontiguousarray(columns[:, part], dtype=np.float64)
        else:
            block = cm_matvec(inverse_t, columns[:, part])
        length = np.sqrt(np.einsum("ij,ij->j", block, block))
        np.divide(block, np.where(length > 0.0, length, 1.0), out=world[:, part])  # zero stays zero
    return world.T


# Normals per block of :func:`normals_to_world`.
NORMAL_BLOCK = 1 << 14


def normals_to_object(normals: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Inverse of :func:`normals_to_world`: ``n = normalize(M3ᵀ·N)``."""
    return normalize(cm_matvec(matrix[:3, :3].T, np.asarray(normals, np.float64).T).T)


def check_matrix(obj) -> np.ndarray:
    matrix = world_matrix(obj)
    if abs(np.linalg.det(matrix[:3, :3])) < 1e-30:
        raise BakeError(f"'{obj.name}' has zero scale on an axis; its normals are undefined")
    return matrix


def corner_vert_array(mesh) -> np.ndarray:
    """Vertex index of every corner (Blender's ``.corner_vert`` attribute)."""
    attribute = mesh.attributes.get(".corner_vert")
    if attribute is None:  # an empty mesh has no corner attribute at all
        return np.zeros(0, np.int32)
    return _ints(attribute.data, "value", len(mesh.loops))


def face_material_indices(mesh) -> np.ndarray:
    attribute = mesh.attributes.get("material_index")
    if attribute is None or attribute.domain != "FACE":
        return np.zeros(len(mesh.polygons), np.int32)
    return _ints(attribute.data, "value", len(mesh.polygons))


def local_positions(mesh) -> np.ndarray:
    attribute = mesh.attributes.get("position")
    if attribute is None:
        return np.zeros((0, 3), np.float32)
    return _floats(attribute.data, "vector", len(mesh.vertices), 3)


def blender_vertex_normals(mesh) -> np.ndarray:
    return _floats(mesh.vertex_normals, "vector", len(mesh.vertices), 3)


def blender_face_normals(mesh) -> np.ndarray:
    """Blender's own polygon normals (Newell's, in float32; (0, 0, 1) for a zero-area face)."""
    return _floats(mesh.polygon_normals, "vector", len(mesh.polygons), 3)


def is_similarity(matrix: np.ndarray, tolerance: float = 1e-6) -> bool:
    """True when ``M3`` is a rotation (or reflection) times a uniform scale, ``M3ᵀM3 = s²I``:
    the only maps that keep angles, so only then are object-space angle-weighted normals,
    mapped to world space, the world-space angle-weighted normals."""
    gram = matrix[:3, :3].T @ matrix[:3, :3]
    scale = np.trace(gram) / 3.0
    return bool(scale > 0.0 and np.abs(gram - scale * np.eye(3)).max() <= tolerance * scale)


def read_sharpness(mesh) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """What splits Blender's smooth fans: each corner's edge (``.corner_edge``), and the
    ``sharp_edge`` (E,) and ``sharp_face`` (F,) flags, None where the mesh has no such
    attribute (nothing sharp, every face smooth)."""
    attribute = mesh.attributes.get(".corner_edge")
    corner_edge = _ints(attribute.data, "value", len(mesh.loops)) if attribute is not None else np.zeros(0, np.int32)
    flags = []
    for name, domain, count in (("sharp_edge", "EDGE", len(mesh.edges)), ("sharp_face", "FACE", len(mesh.polygons))):
        attribute = mesh.attributes.get(name)
        if attribute is None or attribute.domain != domain or attribute.data_type != "BOOLEAN":
            flags.append(None)
            continue
        buffer = np.empty(count, bool)
        attribute.data.foreach_get("value", buffer)
        flags.append(buffer)
    return corner_edge, flags[0], flags[1]


@dataclass
class ObjectArrays:
    """One mesh object as the core sees it."""

    mesh: MeshArrays
    materials: Materials
    matrix: np.ndarray
    source: object = field(repr=False)  # the (evaluated) bpy Mesh the arrays came from

    def fallback_normals(self) -> np.ndarray:
        """Blender's own vertex normals in world space (for vertices with no valid face)."""
        return normals_to_world(blender_vertex_normals(self.source), self.matrix)


def face_start_array(mesh) -> np.ndarray:
    """Each face's first corner. Read into uint32: bpy 4.5 and 5.0 fill an int32 buffer
    for this property 60–90× slower (29 ms against 0.3 ms per million faces, measured)."""
    buffer = np.empty(len(mesh.polygons), np.uint32)
    mesh.polygons.foreach_get("loop_start", buffer)
    return buffer.view(np.int32)


def read_object(obj, mesh, *, corner_normals: bool = False) -> ObjectArrays:
    """Arrays of ``mesh`` (``obj``'s evaluated or original mesh) in world space."""
    matrix = check_matrix(obj)
    face_starts = face_start_array(mesh)
    normals = None
    if corner_normals:
        normals = normals_to_world(_floats(mesh.corner_normals, "vector", len(mesh.loops), 3), matrix)
    materials, rows = read_materials(obj, face_material_indices(mesh))
    arrays = MeshArrays(
        positions=to_world(local_positions(mesh), matrix),
        corner_verts=corner_vert_array(mesh),
        face_starts=face_starts,
        face_material=rows,
        corner_normals=normals,
        mirrored=bool(np.linalg.det(matrix[:3, :3]) < 0.0),
    )
    return ObjectArrays(arrays, materials, matrix, mesh)


def material_settings(material) -> Material:
    """The add-on's coefficients of one Blender material (``material.shading_models``);
    ``Od`` from its diffuse source (``textures.diffuse_source``: where a texture gives it,
    this one colour stands for it only until the texture is read)."""
    if material is None:
        return Material()
    s = material.shading_models
    return Material(
        ka=s.ka,
        kd=s.kd,
        ks=s.ks,
        shininess=s.shininess,
        diffuse_color=diffuse_source(material).color,
        specular_color=tuple(s.specular_color),
        specular_model=s.specular_model,
    )


def read_materials(obj, face_indices: np.ndarray) -> tuple[Materials, np.ndarray]:
    """The object's slot materials as a table, and each face's row in it.

    A face's material index past the last slot takes the last slot, as Blender renders
    it; empty slots and objects without slots take the default material (``Material()``).
    """
    materials, lookup = row_materials(obj)
    if len(lookup) == 1:  # one slot (or none): every face has its row, whatever its index
        rows = np.full(len(face_indices), lookup[0], np.int64)
    else:
        rows = lookup[np.clip(face_indices, 0, len(lookup) - 1)]
    return Materials.from_list([material_settings(m) for m in materials]), rows


def row_materials(obj) -> tuple[list, np.ndarray]:
    """The Blender material of each row of :func:`read_materials`' table (None: the
    default row, last), and the row of each material slot."""
    slots = [_slot_material(obj, i, slot) for i, slot in enumerate(obj.material_slots)]
    materials = [m for m in slots if m is not None]
    lookup = np.full(max(len(slots), 1), len(materials), np.int64)
    row = 0
    for i, m in enumerate(slots):
        if m is not None:
            lookup[i] = row
            row += 1
    return materials + [None], lookup


PREVIEW_TAG = "shading_models_preview"  # custom property marking the bake preview material
# A preview material stands in for what a slot showed before: the slot's link ("DATA" or
# "OBJECT"; DATA when absent) and its object-level material (an ID reference, absent for
# none). The base preview material stands for (DATA, none), the common slot; any other
# slot gets a copy of it carrying its own (``preview_slots.slot_preview``). So what a slot
# showed moves with the slot's material: deleting, moving or adding slots under the
# preview cannot misplace it (issue "Nothing lost III").
PREVIEW_LINK = "shading_models_link"
PREVIEW_OWN = "shading_models_own"


def is_preview_material(material) -> bool:
    return material is not None and bool(material.get(PREVIEW_TAG, False))


# Custom property of an object showing the bake preview: "added" (1 when the preview added
# the object's only slot) and "own" (the object-level materials the preview put aside, by
# number: kept by a fake user and said if their slot is deleted meanwhile). Files baked
# by add-on 0.1.0 hold instead "links" (each slot's link, comma-separated) and str(index)
# (the slot's object material), by slot index: :func:`preview_origin` still reads them.
PREVIEW_STASH = "shading_models_slots"


def preview_origin(obj, index: int, material) -> tuple[str, object]:
    """(link, object-level material) that slot ``index`` of ``obj`` showed before the preview
    material ``material`` replaced it."""
    if PREVIEW_LINK in material:
        return str(material[PREVIEW_LINK]), material.get(PREVIEW_OWN)
    stash = obj.get(PREVIEW_STASH)
    if stash is not None and "links" in stash:  # a preview made by add-on 0.1.0, by slot index
        links = [link for link in stash["links"].split(",") if link]
        return (links[index] if index < len(links) else "DATA"), stash.get(str(index))
    return "DATA", None


def _slot_material(obj, index: int, slot):
    """The slot's material, looking through the bake preview to what the slot showed before."""
    material = slot.material
    if slot.link == "OBJECT" and is_preview_material(material):
        link, own = preview_origin(obj, index, material)
        if link == "OBJECT":
            return own
        mesh = obj.data.materials
        return mesh[index] if index < len(mesh) else None
    return material


def bake_material(obj, material):
    """The material whose coefficients a bake of ``obj`` reads where ``material`` shows on
    one of its slots: ``material`` itself, or, for the bake's preview material, what the
    slot showed before it (None: no material, the default coefficients). The active slot
    first, as the Properties editor shows it."""
    if obj is None or not is_preview_material(material):
        return material
    slots = list(enumerate(obj.material_slots))
    index = obj.active_material_index
    if 0 <= index < len(slots):
        slots.insert(0, slots.pop(index))
    for number, slot in slots:
        if slot.material == material:
            return _slot_material(obj, number, slot)
    return material


def evaluated_mesh(obj, depsgraph):
    """The mesh as the viewport shows it (modifiers applied)."""
    return obj.evaluated_get(depsgraph).data


# Modifier types that move vertices (or edit normals, UVs, weights) and keep the mesh's
# vertices, faces and corners: a topology change comes from one of the others.
KEEP_TOPOLOGY = frozenset({
    "ARMATURE", "CAST", "CLOTH", "COLLISION", "CORRECTIVE_SMOOTH", "CURVE", "DATA_TRANSFER", "DISPLACE", "HOOK",
    "LAPLACIANDEFORM", "LAPLACIANSMOOTH", "LATTICE", "MESH_CACHE", "MESH_DEFORM", "NORMAL_EDIT", "SHRINKWRAP",
    "SIMPLE_DEFORM", "SMOOTH", "SOFT_BODY", "SURFACE", "SURFACE_DEFORM", "UV_PROJECT", "UV_WARP", "VERTEX_WEIGHT_EDIT",
    "VERTEX_WEIGHT_MIX", "VERTEX_WEIGHT_PROXIMITY", "WARP", "WAVE", "WEIGHTED_NORMAL", "PARTICLE_SYSTEM",
})


def topology_error(obj) -> str:
    """The message for a mesh whose modifiers change its topology, naming the modifiers
    (of those enabled in the viewport, whose evaluation the bake reads) that can."""
    enabled = [m for m in obj.modifiers if m.show_viewport]
    suspects = [m for m in enabled if m.type not in KEEP_TOPOLOGY] or enabled
    named = ", ".join(f"'{m.name}' ({m.bl_rna.name.removesuffix(' Modifier')})" for m in suspects)
    one = len(suspects) == 1
    which, it = (f"The modifier {named}", "it") if one else (f"One of the modifiers {named}", "them")
    return (
        f"{which} of '{obj.name}' changes its topology (its vertices or faces), so its vertex colours cannot hold "
        f"the bake: apply {it} (Modifier Properties → ⌄ → Apply), turn {it} off in the viewport, or bake to an image"
    )


def same_topology(obj, evaluated) -> bool:
    """True when ``evaluated`` has the original's vertices, faces and corners, in order."""
    original = obj.data
    if not obj.modifiers:  # only modifiers change topology; skip reading 2 × L indices
        return True
    if (len(original.vertices), len(original.loops), len(original.polygons)) != (
        len(evaluated.vertices),
        len(evaluated.loops),
        len(evaluated.polygons),
    ):
        return False
    return bool(np.array_equal(corner_vert_array(original), corner_vert_array(evaluated)))
