"""Where each model is evaluated on a colour attribute (spec, "Shading models", "Targets")."""

import numpy as np
import pytest

from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials
from addon.shading.models import MODELS, Surface, face_colors, vertex_samples
from addon.shading.normals import face_normals, vertex_normals
from geometry import mesh_of

# Two triangles folded along the shared edge 1-2.
POSITIONS = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0.5)]
FACES = [(0, 1, 2), (1, 3, 2)]


LIGHTING = Lighting(
    lights=(Light("POINT", position=(0.3, 0.2, 2.0)),),
    viewer=Viewer(position=(0.5, -2, 3)),
    attenuation=(1, 0.2, 0.05),
)


def table(materials=(Material(),)):
    return Materials.from_list(list(materials))


def lit(positions, normals, rows, materials=(Material(),)):
    """The illumination equation at the given samples, rows of ``table(materials)``."""
    return illuminate(SurfaceSamples(positions, normals), table(materials).at(rows), LIGHTING)


def test_flat_is_lit_once_per_face_at_its_centroid_with_the_face_normal():
    mesh = mesh_of(POSITIONS, FACES)
    faces = face_normals(mesh)
    colors = face_colors(Surface(mesh, table(), LIGHTING))
    centroids = np.array([np.mean([POSITIONS[i] for i in f], axis=0) for f in FACES])
    np.testing.assert_allclose(colors, lit(centroids, faces.normals, [0, 0]), rtol=1e-6)
    # On a colour attribute every corner of a face takes the face's colour.
    attribute = MODELS["FLAT"].at_vertices(Surface(mesh, table(), LIGHTING))
    assert attribute.domain == "CORNER"
    np.testing.assert_array_equal(attribute.colors, colors[mesh.corner_face])


def test_gouraud_with_one_material_uses_the_point_domain():
    mesh = mesh_of(POSITIONS, FACES)
    normals, _ = vertex_normals(mesh)
    samples, rows, domain = vertex_samples(mesh, normals)
    assert domain == "POINT" and len(samples) == 4
    surface = Surface(mesh, table(), LIGHTING, vertex_normals=normals)
    expected = lit(mesh.positions, normals, np.zeros(4, int))
    np.testing.assert_allclose(surface.shade(samples, rows), expected, rtol=1e-6)
    for model in ("GOURAUD", "PHONG", "FAST_PHONG"):  # PHONG and FAST_PHONG are GOURAUD at the vertices
        colors = MODELS[model].at_vertices(surface)
        assert colors.domain == "POINT", model
        np.testing.assert_allclose(colors.colors, expected, rtol=1e-6, err_msg=model)


def test_faces_of_different_materials_at_a_vertex_need_the_corner_domain():
    red, blue = Material(ks=0, diffuse_color=(1, 0, 0)), Material(ks=0, diffuse_color=(0, 0, 1))
    mesh = mesh_of(POSITIONS, FACES, face_material=[0, 1])
    normals, _ = vertex_normals(mesh)
    samples, rows, domain = vertex_samples(mesh, normals)
    assert domain == "CORNER" and len(samples) == 6
    colors = Surface(mesh, table([red, blue]), LIGHTING, vertex_normals=normals).shade(samples, rows)
    # Corner 1 (vertex 1, face 0, red) and corner 3 (vertex 1, face 1, blue): one vertex, two colours.
    assert colors[1, 2] == 0 and colors[1, 0] > 0
    assert colors[3, 0] == 0 and colors[3, 2] > 0


def test_mesh_normals_split_a_vertex_only_where_they_differ():
    mesh = mesh_of(POSITIONS, FACES)
    faces = face_normals(mesh)
    sharp = faces.normals[mesh.corner_face]  # flat shading: each corner carries its face's normal
    split, _, domain = vertex_samples(mesh_of(POSITIONS, FACES, corner_normals=sharp))
    assert domain == "CORNER"
    np.testing.assert_allclose(split.normals, sharp)
    smooth = vertex_normals(mesh)[0][mesh.corner_verts] + 1e-5  # agree within Blender's compression
    _, _, domain = vertex_samples(mesh_of(POSITIONS, FACES, corner_normals=smooth))
    assert domain == "POINT"


def test_loose_vertices_are_lit_with_material_row_zero():
    mesh = mesh_of(POSITIONS + [(9, 9, 9)], FACES, face_material=[1, 1])
    normals, _ = vertex_normals(mesh, fallback=np.tile([0, 0, 1.0], (5, 1)))
    _, rows, domain = vertex_samples(mesh, normals)
    assert domain == "POINT"
    assert rows.tolist() == [1, 1, 1, 1, 0]


def test_rows_in_use_are_the_distinct_rows_in_order():
    from addon.shading.materials import rows_in_use

    assert rows_in_use(np.full(1000, 2), 4).tolist() == [2]
    assert rows_in_use(np.array([3, 0, 3, 1, 0]), 5).tolist() == [0, 1, 3]
    assert rows_in_use(np.zeros(0, np.int64), 3).tolist() == []


def test_every_model_says_where_it_is_evaluated_and_what_it_equals_on_vertex_colours():
    from addon.shading.models import EVALUATED_AT, ShadingModel

    mesh = mesh_of(POSITIONS, FACES, face_material=[0, 1])
    normals, _ = vertex_normals(mesh)
    surface = Surface(mesh, table([Material(), Material(ks=0.9, specular_model="BLINN")]), LIGHTING, vertex_normals=normals)
    for model in MODELS.values():
        assert model.evaluated_at in EVALUATED_AT, model.id
        if model.vertex_colors_as is not None:  # the bake's note says so: it must be true
            same = MODELS[model.vertex_colors_as].at_vertices(surface)
            got = model.at_vertices(surface)
            assert got.domain == same.domain
            np.testing.assert_array_equal(got.colors, same.colors, err_msg=model.id)
    with pytest.raises(ValueError, match="evaluated at"):
        ShadingModel("CEL", "Cel", "", True, "EVERYWHERE", MODELS["GOURAUD"].at_vertices, MODELS["GOURAUD"].shader)
