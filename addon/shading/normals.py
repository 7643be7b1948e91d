"""Face normals (Newell's method) and vertex normals by face averaging.

docs/theory.md, "Normals": ``N_v = Σ w_f·N_f / |Σ w_f·N_f|`` over the faces around a vertex, with
``w_f = 1`` (UNIFORM, the notes' formula), the face area (AREA) or the face's corner angle
at the vertex (ANGLE). A zero-area face has no normal and takes no part; a vertex whose
sum is zero keeps a fallback normal (Blender's own).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .mesh import FloatArray, IntArray, MeshArrays
from .parallel import chunk_slices
from .vectors import cm_cross, cm_dot, cm_gather, normalize

Weighting = Literal["UNIFORM", "AREA", "ANGLE"]
WEIGHTINGS: tuple[Weighting, ...] = ("UNIFORM", "AREA", "ANGLE")

# A face whose Newell vector is shorter than this fraction of the product of the edge
# vectors it was crossed from (the sine of the angle between them) counts as zero-area:
# float32 positions put a degenerate face's normal at about 1e-7 of that, in a random
# direction, and UNIFORM weighting would give that noise a full vote.
DEGENERATE_SINE = 1e-6


# A vertex whose weighted sum is this small against the sum of its weights has normals
# that cancel (a double-sided face, say): what is left is rounding noise of arbitrary
# direction, so the vertex keeps its fallback normal, as when the sum is exactly zero.
CANCELLED = 1e-9

# Faces per chunk of the fused normal pass (one thread): its (3, chunk) float64 temporaries
# stay in the 2 MB cache. Medians of 7 interleaved runs of the np.add.at pass (ms), 1M-quad
# grid, numpy alone: 2^13 58.1, 2^14 53.8, 2^15 51.5, 2^16 66.1, 2^17 78.6.
FACE_CHUNK = 1 << 15


@dataclass(frozen=True, eq=False)
class FaceNormals:
    """Unit face normals ``N_f`` (zero for degenerate faces) and face areas.

    ``vectors`` is channel-major (3, F); ``normals`` is its (F, 3) view.
    """

    vectors: FloatArray  # (3, F)
    areas: FloatArray  # (F,)

    @property
    def normals(self) -> FloatArray:
        return self.vectors.T

    @property
    def valid(self) -> np.ndarray:
        """Faces that have a normal (non-zero area)."""
        return self.areas > 0.0


def face_normals(mesh: MeshArrays) -> FaceNormals:
    """Newell's polygon normal ``N = ½ Σ v_i × v_{i+1}`` for every face.

    Triangles and quads use the closed forms Newell's sum reduces to (one cross product
    of two edges, or of the two diagonals), which is exact and several times cheaper.
    Positions are taken relative to a vertex of the face so far-from-origin meshes keep
    their precision. A mirrored mesh has its winding reversed in world space, so its
    normals are negated to stay on the side Blender shows as the front.
    """
    groups = _closed_form_groups(mesh)
    if groups is not None:
        return _fused_pass(mesh, groups, None)
    count = mesh.face_count
    sizes = mesh.face_sizes
    doubled, scale = np.zeros((3, count)), np.zeros(count)
    for size in (3, 4):
        faces = np.flatnonzero(sizes == size)
        if len(faces):
            columns = mesh.corner_verts[mesh.face_starts[faces] + np.arange(size)[:, None]]
            doubled[:, faces], scale[faces] = _newell_closed_form(mesh.points, columns)
    other = np.flatnonzero(sizes > 4)
    if len(other):
        doubled[:, other], scale[other] = _newell_ngons(mesh, other)
    vectors, areas = _unit_and_area(doubled, scale, mesh.mirrored)
    return FaceNormals(vectors, areas)


# The faces of one corner count: their indices (None: every face of the mesh) and their
# (n, size) corner vertices.
SizeGroup = tuple[np.ndarray | None, np.ndarray]


def _closed_form_groups(mesh: MeshArrays) -> list[SizeGroup] | None:
    """The faces of a mesh of triangles and quads only, a group per size (the closed forms
    and the fused pass take them); None when a face has another corner count. Spot, the
    bench's sphere and most real meshes mix the two: their quads and triangles then take
    the fused pass too (the sphere's vertex normals: 17.6 ms by the mixed path's
    bincounts, 98k vertices)."""
    size = _uniform_size(mesh)
    if size in (3, 4):
        return [(None, mesh.corner_verts.reshape(mesh.face_count, size))]
    if not mesh.face_count:
        return None
    sizes = mesh.face_sizes
    if sizes.min() < 3 or sizes.max() > 4:
        return None
    groups = []
    for size in (3, 4):
        faces = np.flatnonzero(sizes == size)
        if len(faces):
            groups.append((faces, mesh.corner_verts[mesh.face_starts[faces][:, None] + np.arange(size)]))
    return groups


def _uniform_size(mesh: MeshArrays) -> int:
    """The corner count every face has (0: faces of several sizes, or none)."""
    if not mesh.face_count:
        return 0
    size = (mesh.corner_count // mesh.face_count) if mesh.corner_count % mesh.face_count == 0 else 0
    if size and mesh.face_starts[-1] == mesh.corner_count - size and np.all(np.diff(mesh.face_starts) == size):
        return size
    return 0


def _lengths_and_valid(doubled: FloatArray, scale: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """The lengths of the doubled area vectors (3, F) and which faces have an area, by the
    test of a zero-area face (:data:`DEGENERATE_SINE`) on meshes with faces of more than four
    corners; meshes of triangles and quads make it squared in every pass
    (:func:`_doubled_and_valid`), so within a mesh every pass judges a face alike."""
    length = np.sqrt(np.einsum("ij,ij->j", doubled, doubled))
    return length, length > DEGENERATE_SINE * scale


def has_zero_area_face(mesh: MeshArrays) -> bool:
    """True when a face has no normal by the spec's test (as :func:`face_normals` judges it),
    found chunk by chunk without the unit normals and areas."""
    groups = _closed_form_groups(mesh)
    if groups is None:
        return not face_normals(mesh).valid.all()
    for _, corners in groups:
        for part in chunk_slices(len(corners), FACE_CHUNK):
            if not _doubled_and_valid(_gathered(mesh.points, corners[part])[1])[2].all():
                return True
    return False


def _gathered(points: FloatArray, corners: np.ndarray) -> tuple[np.ndarray, FloatArray]:
    """A chunk's (size, n) corner columns (one contiguous run per corner of the faces) and
    its (3, size, n) corner points, by one ``take`` with ``mode="clip"``, which skips take's
    bounds handling (45 against 48 ms a pass at 1M quads); the bounds are checked here, both
    ends (clip would make -1 vertex 0, and add.at would take it from the end)."""
    columns = np.ascontiguousarray(corners.T, dtype=np.intp)
    low, high = columns.min(), columns.max()
    if low < 0 or high >= points.shape[1]:
        raise IndexError(f"a face corner names vertex {int(low if low < 0 else high)} of {points.shape[1]}")
    return columns, np.take(points, columns, axis=1, mode="clip")


def _unit_and_area(doubled: FloatArray, scale: FloatArray, mirrored: bool) -> tuple[FloatArray, FloatArray]:
    """Unit normals (zero for a degenerate face, negated when mirrored) and areas of the
    doubled area vectors ``doubled`` (3, F), judged degenerate against ``scale`` (F,)."""
    return _unit_and_area_of(doubled, *_lengths_and_valid(doubled, scale), mirrored)


def _unit_and_area_of(doubled: FloatArray, length: FloatArray, valid: np.ndarray,
                      mirrored: bool) -> tuple[FloatArray, FloatArray]:
    """:func:`_unit_and_area` of doubled area vectors whose lengths and test are made."""
    # Dividing by infinity leaves degenerate faces with a zero normal, without masking.
    length_or_inf = np.where(valid, length, np.inf)
    vectors = doubled / (-length_or_inf if mirrored else length_or_inf)
    return vectors, np.where(valid, 0.5 * length, 0.0)


def _fused_pass(mesh: MeshArrays, groups: list[SizeGroup], weighting: Weighting | None) -> FaceNormals | FloatArray:
    """One pass over a mesh of triangles and quads (``groups``: :func:`_closed_form_groups`),
    in chunks of :data:`FACE_CHUNK` faces of one size. Without ``weighting``: the face
    normals. With it (UNIFORM or AREA): the (3, V) sums ``Σ w_f·N_f`` (a fourth row ``Σ w_f``
    for AREA), each chunk's normals added into its vertices while in cache and then dropped
    (no smooth model reads face normals).

    One chunk at a time, on the calling thread: the scatter into the vertices holds the GIL,
    and on the thread pool the chunks' small passes then wait on each other (1M-quad grid in
    a bake, bpy 5.0.1, 2 cores: 152–170 ms on two threads against 107–127 ms on one).
    """
    points = mesh.points
    if weighting is None:
        vectors, areas = np.empty((3, mesh.face_count)), np.empty(mesh.face_count)
        for faces, corners in groups:
            for part in chunk_slices(len(corners), FACE_CHUNK):  # the vertex passes' own test: has_zero_area_face agrees
                doubled, length2, valid = _doubled_and_valid(_gathered(points, corners[part])[1])
                at = part if faces is None else faces[part]
                vectors[:, at], areas[at] = _unit_and_area_of(doubled, np.sqrt(length2), valid, mesh.mirrored)
        return FaceNormals(vectors, areas)
    area = weighting == "AREA"
    # Zeroed by writing, not np.zeros: calloc's fresh pages are mapped to the zero page, and
    # np.add.at's scattered read-then-write faults each page twice, in random order. In a
    # bake (1M-quad grid, bpy 5.0.1, same process, 8 runs interleaved): the normals stage
    # 84 ms with np.zeros against 57 ms filled (numpy alone, reusing freed memory, never
    # sees it).
    sums = np.empty((4 if area else 3, mesh.vertex_count))
    sums.fill(0.0)
    sign = -1.0 if mesh.mirrored else 1.0
    for _, corners in groups:
        for part in chunk_slices(len(corners), FACE_CHUNK):
            columns, gathered = _gathered(points, corners[part])
            doubled, length2, valid = _doubled_and_valid(gathered)
            if area:  # w_f·N_f = ½·doubled: no unit vector needed
                doubled *= np.where(valid, 0.5 * sign, 0.0)
                np.sqrt(length2, out=length2)
                length2 *= valid
                length2 *= 0.5
                rows = [*doubled, length2]
            else:  # dividing by infinity leaves degenerate faces with a zero normal, without masking
                np.sqrt(length2, out=length2)
                length2[~valid] = np.inf
                if mesh.mirrored:
                    np.negative(length2, out=length2)
                doubled /= length2
                rows = doubled
            _add_corner_sums(sums, columns, rows)
    return sums


def _doubled_and_valid(corner: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """:func:`_newell_closed_form` and :func:`_lengths_and_valid` on the gathered corners
    (3, size, n) of a chunk, with fewer temporaries: the crossed vectors are formed in place
    in ``corner`` (scratch), and the test is made squared (``|N|² > s²·|a|²·|b|²``, the same
    test but for rounding at its boundary), which spares two square roots. Returns the doubled
    area vectors (3, n), their squared lengths and which faces have an area."""
    if corner.shape[1] == 3:
        a = np.subtract(corner[:, 1], corner[:, 0], out=corner[:, 1])
        b = np.subtract(corner[:, 2], corner[:, 0], out=corner[:, 2])
    else:
        a = np.subtract(corner[:, 2], corner[:, 0], out=corner[:, 2])
        b = np.subtract(corner[:, 3], corner[:, 1], out=corner[:, 3])
    doubled = np.empty_like(a)
    scratch = corner[:, 0, :]  # free once a and b are formed
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(a[i], b[j], out=doubled[k])
        np.multiply(a[j], b[i], out=scratch[k])
        doubled[k] -= scratch[k]
    scale = np.einsum("ij,ij->j", a, a)
    scale *= np.einsum("ij,ij->j", b, b)
    scale *= DEGENERATE_SINE * DEGENERATE_SINE
    length2 = np.einsum("ij,ij->j", doubled, doubled)
    return doubled, length2, length2 > scale


def _add_corner_sums(sums: FloatArray, columns: np.ndarray, rows) -> None:
    """``sums[r][columns[k]] += rows[r]`` for every corner column ``k``: each face's ``w_f·N_f``
    (and ``w_f``) added into the vertex of each of its corners, in face order. ``np.add.at``
    adds in place where ``bincount`` returns a fresh array to add: measured on the 1M-quad
    grid, 16–18 ms against 23–28 ms for a bincount per column into the window of vertices
    the chunk spans. (Not one ``add.at`` of a (size, n) index against (n,) weights: numpy
    1.26 broadcasts those wrongly, adding only the first column.)"""
    for total, row in zip(sums, rows, strict=True):
        for column in columns:
            np.add.at(total, column, row)


def _newell_closed_form(points: FloatArray, columns: np.ndarray) -> tuple[FloatArray, FloatArray]:
    """Newell's sum for triangles (``(v1−v0)×(v2−v0)``) or quads (``(v2−v0)×(v3−v1)``).

    ``points`` is (3, V); ``columns`` (3 or 4, F) vertex indices, one row per corner of the
    faces (``corners.T``). Returns the (3, F) doubled area vectors and the product of the
    two crossed vectors' lengths (the scale a degenerate face is judged against).
    """
    # One gather of every corner, (3, size, F) (8 against 16 ms at 1M quads for a gather per
    # corner column, of columns copied out of the (F, size) corners).
    corner = np.take(points, columns, axis=1)
    if len(columns) == 3:
        a = corner[:, 1] - corner[:, 0]
        b = corner[:, 2] - corner[:, 0]
    else:
        a = corner[:, 2] - corner[:, 0]
        b = corner[:, 3] - corner[:, 1]
    return cm_cross(a, b), np.sqrt(cm_dot(a, a) * cm_dot(b, b))


def _newell_ngons(mesh: MeshArrays, faces: np.ndarray) -> tuple[FloatArray, FloatArray]:
    """Newell's sum ``Σ v_i × v_{i+1}`` for faces of more than four corners, (3, F)."""
    sizes = mesh.face_sizes[faces]
    starts = mesh.face_starts[faces]
    local_starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    corners = np.repeat(starts - local_starts, sizes) + np.arange(sizes.sum())
    points = mesh.points
    origin = cm_gather(points, mesh.corner_verts[np.repeat(starts, sizes)])
    rel = cm_gather(points, mesh.corner_verts[corners]) - origin
    rel_next = cm_gather(points, mesh.corner_verts[mesh.next_corner[corners]]) - origin
    doubled = np.add.reduceat(cm_cross(rel, rel_next), local_starts, axis=1)
    scale = np.add.reduceat(np.sqrt(cm_dot(rel, rel) * cm_dot(rel_next, rel_next)), local_starts)
    return doubled, scale


def corner_angles(mesh: MeshArrays) -> FloatArray:
    """Interior angle of each face at each corner (radians), for ANGLE weighting."""
    here = cm_gather(mesh.points, mesh.corner_verts)
    to_next = np.take(here, mesh.next_corner, axis=1) - here
    to_prev = np.take(here, mesh.prev_corner, axis=1) - here
    c = cm_cross(to_next, to_prev)
    return np.arctan2(np.sqrt(cm_dot(c, c)), cm_dot(to_next, to_prev))


def _total_weight(mesh: MeshArrays, weighting: Weighting, faces: FaceNormals, groups: IntArray, count: int):
    """Σ w_f in each group (a vertex, or a fan), the scale a cancelled sum is judged against.

    UNIFORM and ANGLE weights are at most 1 and π per face, so their sums of unit normals
    are compared with an absolute bound; AREA weights carry the mesh's scale, so each
    group's total area is summed (one more bincount, only for AREA).
    """
    if weighting != "AREA":
        return 1.0
    return np.bincount(groups, np.repeat(faces.areas, mesh.face_sizes), minlength=count)


def _averaged(
    mesh: MeshArrays, weighting: Weighting, faces: FaceNormals | None, groups: IntArray, count: int
) -> tuple[FloatArray, np.ndarray]:
    """``Σ w_f·N_f / |Σ w_f·N_f|`` over the corners of each of ``count`` groups (``groups``:
    the group of every corner); returns the (count, 3) unit normals (zero where the sum
    cancelled) and the mask of the groups whose sum cancelled."""
    if weighting not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {weighting!r}; expected one of {WEIGHTINGS}")
    sized = _closed_form_groups(mesh) if faces is None and weighting != "ANGLE" and groups is mesh.corner_verts \
        else None
    if sized is not None:
        sums = _fused_pass(mesh, sized, weighting)
        total = sums[3] if weighting == "AREA" else 1.0
        sums = sums[:3]
    else:
        faces = faces if faces is not None else face_normals(mesh)
        sums = _corner_sums(mesh, weighting, faces, groups, count)
        total = _total_weight(mesh, weighting, faces, groups, count)
    # Normalised in place: a (3, V) array fewer to fault in.
    length = np.einsum("ij,ij->j", sums, sums)
    np.sqrt(length, out=length)
    cancelled = length <= CANCELLED * total
    length[cancelled] = np.inf  # a cancelled sum becomes zero
    sums /= length
    return sums.T, cancelled


def _corner_sums(mesh: MeshArrays, weighting: Weighting, faces: FaceNormals, groups: IntArray, count: int) -> FloatArray:
    """(3, count) ``Σ w_f·N_f`` over the corners of each group, each corner taking its face's."""
    # Degenerate faces already carry a zero normal, so they drop out of every sum.
    face_vectors = faces.vectors * faces.areas if weighting == "AREA" else faces.vectors
    angles = corner_angles(mesh) if weighting == "ANGLE" else None
    corner_face = mesh.corner_face
    sums = np.empty((3, count))
    for k in range(3):
        # Spread each face's component over its corners, then add them up per group.
        weights = face_vectors[k].take(corner_face)
        if angles is not None:
            weights *= angles
        sums[k] = np.bincount(groups, weights, minlength=count)
    return sums


def _fallback(fallback: FloatArray | Callable[[], FloatArray]) -> FloatArray:
    return normalize(np.asarray(fallback() if callable(fallback) else fallback, np.float64).reshape(-1, 3))


def vertex_normals(
    mesh: MeshArrays,
    weighting: Weighting = "UNIFORM",
    faces: FaceNormals | None = None,
    fallback: FloatArray | Callable[[], FloatArray] | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """Face-averaged unit vertex normals ``N_v`` (docs/theory.md, "Normals").

    Returns ``(normals, fell_back)``: the (V, 3) normals (a view of a channel-major
    array) and a mask of the vertices whose weighted sum was zero (loose vertices, or
    only degenerate faces around them). Those take ``fallback`` (Blender's vertex normal;
    a callable is only called when needed) where given, else stay zero.
    """
    normals, fell_back = _averaged(mesh, weighting, faces, mesh.corner_verts, mesh.vertex_count)
    if fallback is not None and fell_back.any():
        normals[fell_back] = _fallback(fallback)[fell_back]
    return normals, fell_back


# --- smooth fans: the mesh's sharp edges and flat faces respected -----------------------------


def smooth_fans(
    mesh: MeshArrays, corner_edge: IntArray, sharp_edge: np.ndarray | None = None, sharp_face: np.ndarray | None = None
) -> IntArray:
    """The smooth fan of every corner, as Blender groups corners for its own normals.

    The corners around a vertex form one fan where consecutive faces meet across a
    smooth edge: an edge of exactly two faces that run along it in opposite directions
    (consistent winding), not marked sharp, with neither face flat (``sharp_face``). A
    sharp edge, a flat face, a boundary or a non-manifold edge splits the fan there, so a
    flat face's corners are each a fan of one. ``corner_edge`` (L,) is each corner's edge
    (from its vertex to the next corner's, Blender's ``.corner_edge``); ``sharp_edge`` (E,)
    and ``sharp_face`` (F,) are Blender's attributes, None when absent (nothing sharp).
    Returns (L,) labels: corners with one label are one fan (a label is one of its corners).

    As in Blender, a mesh with no sharp edge and no flat face is not split at all (its
    corner normals are its vertex normals, non-manifold edges and flipped faces included):
    then each vertex is one fan.
    """
    if not _any(sharp_edge) and not _any(sharp_face):
        first = np.zeros(mesh.vertex_count, np.int64)
        first[mesh.corner_verts[::-1]] = np.arange(mesh.corner_count)[::-1]
        return first[mesh.corner_verts]
    corner_edge = np.asarray(corner_edge, np.int64)
    edge_count = int(corner_edge.max()) + 1 if len(corner_edge) else 0
    if sharp_edge is not None:
        edge_count = max(edge_count, len(sharp_edge))
    uses = np.bincount(corner_edge, minlength=edge_count)
    order = np.argsort(corner_edge, kind="stable")
    first = np.cumsum(uses) - uses
    two = np.flatnonzero(uses == 2)
    c1, c2 = order[first[two]], order[first[two] + 1]
    f1, f2 = mesh.corner_face[c1], mesh.corner_face[c2]
    nxt = mesh.next_corner
    # c1 runs a → b; the other face must run b → a, so c2's next corner is at a.
    smooth = (mesh.corner_verts[c1] == mesh.corner_verts[nxt[c2]]) & (f1 != f2)
    if sharp_edge is not None:
        smooth &= ~np.asarray(sharp_edge, bool)[two]
    if sharp_face is not None:
        flat = np.asarray(sharp_face, bool)
        smooth &= ~flat[f1] & ~flat[f2]
    c1, c2 = c1[smooth], c2[smooth]
    # Across the edge a → b: the corners at a are c1 and next(c2), those at b next(c1) and c2.
    return _components(mesh.corner_count, np.concatenate([c1, nxt[c1]]), np.concatenate([nxt[c2], c2]))


def _any(flags: np.ndarray | None) -> bool:
    return flags is not None and bool(np.any(flags))


def _components(count: int, a: IntArray, b: IntArray) -> IntArray:
    """Connected components of ``count`` nodes joined by the pairs (a[k], b[k]): each node's
    label is its component's root. Hook the larger root under the smaller, then jump
    pointers until every node points at its root; repeat until every pair agrees."""
    label = np.arange(count)
    while True:
        la, lb = label[a], label[b]
        differ = la != lb
        if not differ.any():
            return label
        np.minimum.at(label, np.maximum(la, lb)[differ], np.minimum(la, lb)[differ])
        while True:
            jumped = label[label]
            if np.array_equal(jumped, label):
                break
            label = jumped


def fan_normals(
    mesh: MeshArrays,
    fans: IntArray,
    weighting: Weighting = "UNIFORM",
    faces: FaceNormals | None = None,
    fallback: FloatArray | Callable[[], FloatArray] | None = None,
) -> FloatArray:
    """(L, 3) corner normals: ``N = Σ w_f·N_f / |Σ w_f·N_f|`` over the faces of each corner's
    smooth fan (:func:`smooth_fans`), the face average restricted to the fan. A fan whose
    sum is zero takes the ``fallback`` normal of its vertex (Blender's), else stays zero."""
    normals, cancelled = _averaged(mesh, weighting, faces, np.asarray(fans, np.int64), mesh.corner_count)
    corner = np.take(normals, fans, axis=0)
    fell_back = cancelled[fans]
    if fallback is not None and fell_back.any():
        corner[fell_back] = _fallback(fallback)[mesh.corner_verts[fell_back]]
    return corner
