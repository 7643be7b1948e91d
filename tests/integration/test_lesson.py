"""docs/theory.md's worked example, checked against the add-on's own bake.

The example: a fold of two triangles (a floor in z = 0 and a wall in x = 0 meeting along
the y axis), so the vertex at the origin has the face-averaged normal (1, 0, 1)/√2; one
point light at (3, 0, 4), five away; a camera at (6, 0, 8), on the same line twice as far.
The numbers below are the ones written in theory.md ("A worked example"), as literals: if
the add-on or the doc changes, this test says which one to fix.
"""

import bpy
import numpy as np
import pytest

import scenes
from scenes import colors, select_only

# As written in docs/theory.md, "A worked example".
PHONG_N10 = (0.821109, 0.543521, 0.404727)
BLINN_N40 = (0.822219, 0.544631, 0.405837)
VERTEX = 1  # the fold's vertex at the origin


def fold():
    """The example's mesh: C(−1,0,0), V(0,0,0), W(0,1,0), D(0,0,−1); the floor C-V-W faces +z,
    the wall V-D-W faces +x."""
    mesh = bpy.data.meshes.new("Fold")
    mesh.from_pydata([(-1, 0, 0), (0, 0, 0), (0, 1, 0), (0, 0, -1)], [], [(0, 1, 2), (1, 3, 2)])
    obj = bpy.data.objects.new("Fold", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


@pytest.fixture
def example():
    scene = bpy.context.scene
    scene.shading_models.ambient_color = (1.0, 1.0, 1.0)
    scene.shading_models.ambient_intensity = 0.5  # Ia = 0.5
    scene.shading_models.attenuation = (1.0, 0.0, 0.04)  # f_att(5) = 1/(1 + 0.04·25) = 0.5
    obj = fold()
    mat = scenes.material("Example", ka=0.2, kd=0.6, ks=0.4, shininess=10, diffuse_color=(0.8, 0.4, 0.2),
                          specular_color=(1.0, 1.0, 1.0), specular_model="PHONG")
    obj.data.materials.append(mat)
    scenes.point_light((3, 0, 4), intensity=2.0)  # Il = 2 (white)
    scenes.camera((6, 0, 8))
    scenes.update()
    select_only(obj)
    return obj, mat


def test_the_normal_is_the_average_of_the_two_face_normals(example):
    obj, _ = example
    np.testing.assert_allclose(obj.data.polygons[0].normal, (0, 0, 1), atol=1e-7)
    np.testing.assert_allclose(obj.data.polygons[1].normal, (1, 0, 0), atol=1e-7)


def test_the_worked_example_at_the_fold_vertex_is_the_bakes_value(example):
    obj, _ = example
    assert bpy.ops.shading_models.bake(model="GOURAUD", weighting="UNIFORM", color_type="FLOAT_COLOR") == {"FINISHED"}
    attribute = obj.data.color_attributes["Gouraud"]
    assert attribute.domain == "POINT"
    np.testing.assert_allclose(colors(obj.data, "Gouraud")[VERTEX, :3], PHONG_N10, atol=1e-6, rtol=0)


def test_blinn_with_four_times_the_exponent_gives_nearly_the_same_highlight(example):
    """The doc's exercise: here V = L, so H = L and N·H = N·L; (N·H)^40 ≈ (R·V)^10."""
    obj, mat = example
    mat.shading_models.specular_model = "BLINN"
    mat.shading_models.shininess = 40
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Blinn") == {"FINISHED"}
    np.testing.assert_allclose(colors(obj.data, "Blinn")[VERTEX, :3], BLINN_N40, atol=1e-6, rtol=0)
