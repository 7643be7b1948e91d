"""Face normals and face-averaged vertex normals (spec, "Inputs")."""

import math

import numpy as np
import pytest

from addon.shading import normals as normals_module
from addon.shading.mesh import MeshArrays
from addon.shading.normals import (
    FaceNormals,
    _components,
    _corner_sums,
    _newell_closed_form,
    _newell_ngons,
    _unit_and_area,
    face_normals,
    fan_normals,
    has_zero_area_face,
    smooth_fans,
    vertex_normals,
)
from addon.shading.vectors import normalize
from geometry import mesh_of

CUBE_POSITIONS = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
CUBE_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def cube():
    return mesh_of(CUBE_POSITIONS, CUBE_FACES)


def test_cube_face_normals_and_areas():
    faces = face_normals(cube())
    np.testing.assert_allclose(faces.normals, [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(faces.areas, 1.0)


@pytest.mark.parametrize("weighting", ["UNIFORM", "AREA", "ANGLE"])
def test_cube_corner_normal_is_the_diagonal(weighting):
    normals, fell_back = vertex_normals(cube(), weighting)
    centred = np.array(CUBE_POSITIONS, float) - 0.5
    np.testing.assert_allclose(normals, normalize(centred), atol=1e-12)
    assert not fell_back.any()


def test_uniform_area_and_angle_weightings_of_a_known_vertex():
    # Vertex 0 at the origin is shared by a flat triangle A (normal +Z, area 2, right angle
    # at the origin) and a wall triangle B (normal -Y, area 0.5, 45° at the origin).
    positions = [(0, 0, 0), (2, 0, 0), (0, 2, 0), (1, 0, 1)]
    mesh = mesh_of(positions, [(0, 1, 2), (0, 1, 3)])
    faces = face_normals(mesh)
    np.testing.assert_allclose(faces.normals, [[0, 0, 1], [0, -1, 0]], atol=1e-15)
    np.testing.assert_allclose(faces.areas, [2.0, 1.0])
    n_a, n_b = np.array([0, 0, 1.0]), np.array([0, -1.0, 0])
    expected = {
        "UNIFORM": n_a + n_b,
        "AREA": 2.0 * n_a + 1.0 * n_b,
        "ANGLE": (math.pi / 2) * n_a + (math.pi / 4) * n_b,
    }
    for weighting, direction in expected.items():
        normals, _ = vertex_normals(mesh, weighting)
        np.testing.assert_allclose(normals[0], direction / np.linalg.norm(direction), atol=1e-12, err_msg=weighting)


def test_zero_area_faces_take_no_part_and_get_no_normal():
    positions = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (0, 0, 0)]
    good = mesh_of(positions[:3], [(0, 1, 2)])
    # Append a collinear triangle and one with two coincident corners, both touching vertex 0.
    bad = mesh_of(positions, [(0, 1, 2), (0, 1, 3), (0, 4, 2)])
    faces = face_normals(bad)
    np.testing.assert_array_equal(faces.areas[1:], 0.0)
    np.testing.assert_array_equal(faces.normals[1:], 0.0)
    normals, _ = vertex_normals(bad, "UNIFORM")
    np.testing.assert_allclose(normals[:3], vertex_normals(good)[0], atol=1e-15)
    assert np.all(np.isfinite(normals))


def test_loose_and_isolated_vertices_keep_the_fallback():
    positions = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (5, 5, 5)]
    mesh = mesh_of(positions, [(0, 1, 2)])
    fallback = np.array([[0, 0, 1]] * 3 + [[0, 3, 4]], float)
    calls = []
    normals, fell_back = vertex_normals(mesh, "UNIFORM", fallback=lambda: calls.append(1) or fallback)
    assert fell_back.tolist() == [False, False, False, True]
    np.testing.assert_allclose(normals[3], [0, 0.6, 0.8])
    assert calls == [1]
    untouched = mesh_of(positions[:3], [(0, 1, 2)])
    vertex_normals(untouched, fallback=lambda: calls.append(2))
    assert calls == [1], "the fallback is read only when a vertex needs it"


def test_newell_on_a_regular_pentagon_and_a_non_planar_quad():
    angles = np.arange(5) * 2 * math.pi / 5
    pentagon = np.stack([np.cos(angles), np.sin(angles), np.full(5, 3.0)], 1)
    faces = face_normals(mesh_of(pentagon, [range(5)]))
    np.testing.assert_allclose(faces.normals[0], [0, 0, 1], atol=1e-15)
    assert faces.areas[0] == pytest.approx(5 / 2 * math.sin(2 * math.pi / 5))
    quad = np.array([(0, 0, 0), (1, 0, 0.3), (1, 1, 0), (0, 1, 0.2)])
    direct = sum(np.cross(quad[i], quad[(i + 1) % 4]) for i in range(4))
    got = face_normals(mesh_of(quad, [range(4)]))
    np.testing.assert_allclose(got.normals[0], direct / np.linalg.norm(direct), atol=1e-14)
    assert got.areas[0] == pytest.approx(np.linalg.norm(direct) / 2)


def test_closed_forms_agree_with_the_general_newell_sum():
    rng = np.random.default_rng(3)
    positions = rng.normal(size=(40, 3))
    faces = [rng.choice(40, size=k, replace=False) for k in [3, 4, 3, 4, 6, 4, 3, 5]]
    mesh = mesh_of(positions, faces)
    doubled, _ = _newell_ngons(mesh, np.arange(mesh.face_count))
    np.testing.assert_allclose(face_normals(mesh).normals, normalize(doubled.T), atol=1e-12)


def test_far_from_the_origin_keeps_precision_and_mirroring_flips():
    mesh = cube()
    far = MeshArrays(mesh.positions + 1e7, mesh.corner_verts, mesh.face_starts)
    np.testing.assert_allclose(face_normals(far).normals, face_normals(mesh).normals, atol=1e-9)
    mirrored = MeshArrays(mesh.positions * [-1, 1, 1], mesh.corner_verts, mesh.face_starts, mirrored=True)
    np.testing.assert_allclose(face_normals(mirrored).normals, face_normals(mesh).normals * [-1, 1, 1], atol=1e-15)


def test_unknown_weighting_is_refused():
    with pytest.raises(ValueError, match="weighting"):
        vertex_normals(cube(), "MEDIAN")


# --- smooth fans ------------------------------------------------------------------------------


def corner_edges(mesh):
    """Each corner's edge index (its vertex → the next corner's), numbered by first use; the edges' vertex pairs."""
    ends = zip(mesh.corner_verts, mesh.corner_verts[mesh.next_corner], strict=True)
    pairs = [tuple(sorted((int(a), int(b)))) for a, b in ends]
    index = {}
    for pair in pairs:
        index.setdefault(pair, len(index))
    return np.array([index[p] for p in pairs]), list(index)


def sharp(edges, *vertex_pairs):
    return np.array([pair in {tuple(sorted(p)) for p in vertex_pairs} for pair in edges])


def test_a_cube_with_flat_faces_has_face_normals_at_its_corners():
    mesh = cube()
    corner_edge, _ = corner_edges(mesh)
    fans = smooth_fans(mesh, corner_edge, sharp_face=np.ones(6, bool))
    assert len(np.unique(fans)) == 24
    for weighting in ("UNIFORM", "AREA", "ANGLE"):
        normals = fan_normals(mesh, fans, weighting)
        np.testing.assert_allclose(normals, face_normals(mesh).normals[mesh.corner_face], atol=1e-15)


def test_with_nothing_sharp_each_vertex_is_one_fan_and_the_average_is_the_notes_formula():
    mesh = cube()
    corner_edge, edges = corner_edges(mesh)
    for flags in ({}, {"sharp_edge": np.zeros(len(edges), bool), "sharp_face": np.zeros(6, bool)}):
        fans = smooth_fans(mesh, corner_edge, **flags)
        assert len(np.unique(fans)) == 8
        np.testing.assert_allclose(fan_normals(mesh, fans), vertex_normals(mesh)[0][mesh.corner_verts], atol=1e-15)


def test_sharp_edges_split_a_fan_only_where_they_cut_it_apart():
    mesh = cube()
    corner_edge, edges = corner_edges(mesh)
    faces = face_normals(mesh).normals
    # One sharp edge (0–1, between x = 0 and y = 0) leaves the closed fans of its ends connected.
    fans = smooth_fans(mesh, corner_edge, sharp(edges, (0, 1)))
    assert len(np.unique(fans)) == 8
    # With 0–2 (between x = 0 and z = 0) too, vertex 0's face x = 0 stands alone: 9 fans.
    fans = smooth_fans(mesh, corner_edge, sharp(edges, (0, 1), (0, 2)))
    assert len(np.unique(fans)) == 9
    normals = fan_normals(mesh, fans)
    for corner in np.flatnonzero(mesh.corner_verts == 0):
        own = faces[mesh.corner_face[corner]]
        expected = own if own[0] < 0 else normalize(faces[2] + faces[4])  # −X alone; −Y with −Z
        np.testing.assert_allclose(normals[corner], expected, atol=1e-12)
    others = mesh.corner_verts != 0
    np.testing.assert_allclose(normals[others], vertex_normals(mesh)[0][mesh.corner_verts[others]], atol=1e-15)


def test_an_edge_of_three_faces_or_of_two_faces_wound_apart_splits_once_anything_is_sharp():
    # Three triangles on the edge 0–1, and one more triangle beside, whose outer edge is sharp.
    positions = [(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -1, 0.2), (0.5, 0, 1), (-1, 1, 0)]
    mesh = mesh_of(positions, [(0, 1, 2), (1, 0, 3), (0, 1, 4), (0, 2, 5)])
    corner_edge, edges = corner_edges(mesh)
    joined = smooth_fans(mesh, corner_edge)
    assert len(np.unique(joined)) == mesh.vertex_count  # nothing sharp: no split at all, as Blender
    fans = smooth_fans(mesh, corner_edge, sharp(edges, (2, 5)))
    corner_at_0 = np.flatnonzero(mesh.corner_verts == 0)
    # At vertex 0: the three faces on 0–1 are each alone; faces 0 and 3 still meet across 0–2.
    assert len(np.unique(fans[corner_at_0])) == 3
    flipped = mesh_of(positions[:4], [(0, 1, 2), (0, 1, 3)])  # both run 0 → 1
    corner_edge, edges = corner_edges(flipped)
    assert len(np.unique(smooth_fans(flipped, corner_edge))) == 4
    assert len(np.unique(smooth_fans(flipped, corner_edge, sharp(edges, (1, 2))))) == 6


def test_fans_are_the_connected_components_of_their_smooth_edges():
    rng = np.random.default_rng(5)
    count = 300
    a, b = rng.integers(0, count, 200), rng.integers(0, count, 200)
    labels = _components(count, a, b)
    parent = list(range(count))  # a plain union-find

    def root(x):
        while parent[x] != x:
            x = parent[x]
        return x

    for x, y in zip(a, b, strict=True):
        parent[root(x)] = root(y)
    roots = [root(x) for x in range(count)]
    for x in range(count):
        for y in range(x + 1, count):
            assert (labels[x] == labels[y]) == (roots[x] == roots[y])


def test_a_fan_whose_normals_cancel_takes_the_fallback_of_its_vertex():
    positions = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    mesh = mesh_of(positions, [(0, 1, 2), (0, 2, 1)])  # a double-sided triangle
    corner_edge, edges = corner_edges(mesh)
    fans = smooth_fans(mesh, corner_edge, sharp_face=np.array([False, False]), sharp_edge=sharp(edges, (5, 5)))
    fallback = np.array([[0, 0, 2.0], [0, 1, 0], [1, 0, 0]])
    normals = fan_normals(mesh, fans, fallback=fallback)
    np.testing.assert_allclose(normals, normalize(fallback)[mesh.corner_verts], atol=1e-15)


def wavy_grid(side: int, triangles: bool = False, shuffle: bool = False, seed: int = 3) -> MeshArrays:
    """A height field of side² vertices, as quads or split into triangles; ``shuffle``
    numbers its vertices at random (no locality for the windows of the fused pass)."""
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(side - 1), np.arange(side - 1), indexing="ij")
    v0 = (i * side + j).ravel()
    quads = np.stack([v0, v0 + 1, v0 + side + 1, v0 + side], 1)
    x, y = np.meshgrid(np.linspace(-1, 1, side), np.linspace(-1, 1, side), indexing="ij")
    positions = np.stack([x.ravel(), y.ravel(), 0.2 * np.sin(3 * x.ravel()) * np.cos(2 * y.ravel())], 1)
    positions += rng.normal(scale=1e-3, size=positions.shape)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]) if triangles else quads
    if shuffle:
        order = rng.permutation(len(positions))
        positions = positions[np.argsort(order)]
        faces = order[faces]
    size = faces.shape[1]
    return MeshArrays(positions, faces.ravel(), np.arange(len(faces)) * size)


@pytest.mark.parametrize("triangles", [False, True])
@pytest.mark.parametrize("shuffle", [False, True])
@pytest.mark.parametrize("weighting", ["UNIFORM", "AREA"])
def test_the_fused_pass_sums_what_the_per_corner_sums_do(weighting, shuffle, triangles):
    """Quads or triangles, vertices numbered in order or at random (each chunk's corners then
    scattered over the whole mesh): the same normals and sums as spreading every face over
    its corners and counting per vertex, to rounding."""
    mesh = wavy_grid(150, triangles, shuffle)  # > FACE_CHUNK faces as triangles: several chunks
    faces = face_normals(mesh)  # the fused pass without weights
    normals, fell_back = vertex_normals(mesh, weighting)  # the fused pass with them
    size = mesh.corner_count // mesh.face_count
    closed = _newell_closed_form(mesh.points, mesh.corner_verts.reshape(-1, size).T)
    reference = FaceNormals(*_unit_and_area(*closed, mesh.mirrored))  # every face at once
    np.testing.assert_array_equal(faces.vectors, reference.vectors)
    np.testing.assert_array_equal(faces.areas, reference.areas)
    sums = _corner_sums(mesh, weighting, reference, mesh.corner_verts, mesh.vertex_count)
    np.testing.assert_allclose(normals, normalize(sums.T), atol=1e-14)
    assert not fell_back.any()


def mixed_grid(side: int, shuffle: bool = False) -> MeshArrays:
    """:func:`wavy_grid`'s quads with every third one split into two triangles, faces of
    both sizes interleaved (as on Spot or a UV sphere's poles, but throughout)."""
    grid = wavy_grid(side, shuffle=shuffle)
    quads = grid.corner_verts.reshape(-1, 4)
    split = np.arange(len(quads)) % 3 == 1
    faces: list = []
    for quad, halve in zip(quads.tolist(), split, strict=True):
        faces += [quad[:3], [quad[0], quad[2], quad[3]]] if halve else [quad]
    return mesh_of(grid.positions, faces)


@pytest.mark.parametrize("shuffle", [False, True])
@pytest.mark.parametrize("weighting", ["UNIFORM", "AREA"])
def test_the_fused_pass_takes_meshes_of_triangles_and_quads(monkeypatch, weighting, shuffle):
    """A mesh of triangles and quads goes through the fused pass a size at a time: each
    face's normal and area as the closed form gives it, the vertex sums as spreading every
    face over its corners does, to rounding; and a squashed triangle is found as
    face_normals judges it."""
    monkeypatch.setattr(normals_module, "FACE_CHUNK", 1000)  # several chunks of each size
    mesh = mixed_grid(90, shuffle)
    assert set(mesh.face_sizes.tolist()) == {3, 4} and normals_module._closed_form_groups(mesh) is not None
    faces = face_normals(mesh)
    doubled, scale = np.zeros((3, mesh.face_count)), np.zeros(mesh.face_count)
    for size in (3, 4):
        of_size = np.flatnonzero(mesh.face_sizes == size)
        columns = mesh.corner_verts[mesh.face_starts[of_size] + np.arange(size)[:, None]]
        doubled[:, of_size], scale[of_size] = _newell_closed_form(mesh.points, columns)
    reference = FaceNormals(*_unit_and_area(doubled, scale, mesh.mirrored))
    np.testing.assert_allclose(faces.vectors, reference.vectors, atol=1e-15)
    np.testing.assert_allclose(faces.areas, reference.areas, rtol=1e-14)
    normals, fell_back = vertex_normals(mesh, weighting)
    sums = _corner_sums(mesh, weighting, reference, mesh.corner_verts, mesh.vertex_count)
    np.testing.assert_allclose(normals, normalize(sums.T), atol=1e-14)
    assert not fell_back.any() and not has_zero_area_face(mesh)
    triangle = int(np.flatnonzero(mesh.face_sizes == 3)[len(mesh.face_sizes) // 4])
    ring = mesh.corner_verts[mesh.face_starts[triangle]:mesh.face_starts[triangle] + 3]
    moved = mesh.positions.copy()
    moved[ring[2]] = 0.5 * (moved[ring[0]] + moved[ring[1]])  # onto its opposite edge
    squashed = MeshArrays(moved, mesh.corner_verts, mesh.face_starts)
    valid = face_normals(squashed).valid
    assert not valid[triangle] and has_zero_area_face(squashed)


def test_the_fused_pass_in_chunks_and_at_once_agree(monkeypatch):
    """Many small chunks and one chunk of the whole mesh: the same normals, to rounding."""
    mesh = wavy_grid(200)
    monkeypatch.setattr(normals_module, "FACE_CHUNK", 1000)
    chunked = vertex_normals(mesh)[0]
    monkeypatch.setattr(normals_module, "FACE_CHUNK", mesh.face_count)
    whole = vertex_normals(mesh)[0]
    np.testing.assert_allclose(chunked, whole, atol=1e-14)
    # Degenerate faces and mirroring go through the fused pass as through face_normals.
    flat = mesh.positions * [1.0, 1.0, 0.0]
    upward, _ = vertex_normals(MeshArrays(flat, mesh.corner_verts, mesh.face_starts))
    mirrored, _ = vertex_normals(MeshArrays(flat, mesh.corner_verts, mesh.face_starts, mirrored=True))
    np.testing.assert_allclose(np.abs(upward[:, 2]), 1.0, atol=1e-12)
    np.testing.assert_array_equal(mirrored, -upward)
    # A face squashed to a segment has no normal and no vote, in the fused pass too.
    squashed = flat.copy()
    squashed[mesh.corner_verts[2]] = squashed[mesh.corner_verts[1]]
    squashed[mesh.corner_verts[3]] = squashed[mesh.corner_verts[0]]
    squashed_mesh = MeshArrays(squashed, mesh.corner_verts, mesh.face_starts)
    faces = face_normals(squashed_mesh)
    normals, fell_back = vertex_normals(squashed_mesh)
    assert faces.areas[0] == 0.0 and not faces.vectors[:, 0].any()
    corner = mesh.corner_verts[0]  # the grid's corner vertex: only in the squashed face
    assert np.flatnonzero(fell_back).tolist() == [corner] and not normals[corner].any()
    others = np.arange(mesh.vertex_count) != corner
    np.testing.assert_allclose(normals[others], upward[others], atol=1e-12)


@pytest.mark.parametrize("triangles", [False, True])
def test_a_zero_area_face_is_found_as_face_normals_judges_it(monkeypatch, triangles):
    """has_zero_area_face says what face_normals' valid mask says: on a wavy grid (none), with
    one face squashed to a segment or to a sliver of sine 1e-7 anywhere (in any chunk), and
    on a mesh of mixed sizes (the general path)."""
    monkeypatch.setattr(normals_module, "FACE_CHUNK", 1000)  # several chunks
    mesh = wavy_grid(60, triangles)
    assert not has_zero_area_face(mesh) and face_normals(mesh).valid.all()
    size = mesh.corner_count // mesh.face_count
    for face in (0, mesh.face_count // 2, mesh.face_count - 1):
        ring = mesh.corner_verts[face * size:(face + 1) * size]
        for squash in (0.0, 1e-7):  # onto the line of its first two corners, then just off it
            moved = mesh.positions.copy()
            a, b = moved[ring[0]], moved[ring[1]]
            for k, vertex in enumerate(ring[2:], start=2):
                moved[vertex] = a + (b - a) * (k + 1.0) + squash * np.cross(b - a, (0.0, 0.0, 1.0))
            squashed = MeshArrays(moved, mesh.corner_verts, mesh.face_starts)
            valid = face_normals(squashed).valid
            assert not valid[face]  # a sliver of sine 1e-7 counts as zero-area, as a segment does
            assert has_zero_area_face(squashed) == (not valid.all())
    mixed = mesh_of(
        [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (3, 0, 0), (4, 0, 0)],
        [(0, 1, 2, 3), (1, 4, 2), (0, 1, 4, 5, 6)],  # the pentagon's corners lie on one line
    )
    assert has_zero_area_face(mixed) and face_normals(mixed).valid.tolist() == [True, True, False]
    assert not has_zero_area_face(mesh_of(mixed.positions, [(0, 1, 2, 3), (1, 4, 2)]))


def test_a_corner_naming_no_vertex_raises_in_the_fused_pass():
    """The fused pass gathers without take's bounds handling: a vertex index past the last
    or below zero still raises, as it did."""
    mesh = wavy_grid(20)
    for bad in (mesh.vertex_count, -1):
        corners = mesh.corner_verts.copy()
        corners[5] = bad
        with pytest.raises(IndexError):
            vertex_normals(MeshArrays(mesh.positions, corners, mesh.face_starts))


@pytest.mark.parametrize("triangles", [False, True])
def test_blender_int32_corner_indices_are_kept_and_give_the_same_normals(monkeypatch, triangles):
    """MeshArrays keeps int32 corner indices (Blender's own) without an int64 copy; every
    normals path gives the same bits from them as from int64, and bad indices still raise as they did."""
    monkeypatch.setattr(normals_module, "FACE_CHUNK", 1000)  # several chunks
    wide = wavy_grid(60, triangles, shuffle=True)
    narrow = MeshArrays(wide.positions, wide.corner_verts.astype(np.int32), wide.face_starts)
    assert narrow.corner_verts.dtype == np.int32 and wide.corner_verts.dtype == np.int64
    given = wide.corner_verts.astype(np.int32)
    assert MeshArrays(wide.positions, given, wide.face_starts).corner_verts.base is given  # not copied
    for weighting in ("UNIFORM", "AREA", "ANGLE"):
        for got, expected in zip(vertex_normals(narrow, weighting), vertex_normals(wide, weighting), strict=True):
            np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(face_normals(narrow).vectors, face_normals(wide).vectors)
    np.testing.assert_array_equal(face_normals(narrow).areas, face_normals(wide).areas)
    assert has_zero_area_face(narrow) == has_zero_area_face(wide) is False
    edges, _ = corner_edges(wide)
    fans_wide, fans_narrow = smooth_fans(wide, edges, None, None), smooth_fans(narrow, edges, None, None)
    np.testing.assert_array_equal(fans_narrow, fans_wide)
    np.testing.assert_array_equal(fan_normals(narrow, fans_narrow, "UNIFORM"), fan_normals(wide, fans_wide, "UNIFORM"))
    for bad in (narrow.vertex_count, -1):
        corners = given.copy()
        corners[5] = bad
        with pytest.raises(IndexError):
            vertex_normals(MeshArrays(wide.positions, corners, wide.face_starts))
    corners = given.copy()
    corners[5] = narrow.vertex_count
    with pytest.raises(IndexError):
        has_zero_area_face(MeshArrays(wide.positions, corners, wide.face_starts))
