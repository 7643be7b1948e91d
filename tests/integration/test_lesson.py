"""docs/theory.md's worked examples and its classroom scene, checked against the add-on's own bakes.

The example: a fold of two triangles (a floor in z = 0 and a wall in x = 0 meeting along
the y axis), so the vertex at the origin has the face-averaged normal (1, 0, 1)/√2; one
point light at (3, 0, 4), five away; a camera at (6, 0, 8), on the same line twice as far.
The numbers below are the ones written in theory.md ("A worked example"), as literals: if
the add-on or the doc changes, this test says which one to fix.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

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


def white_ambient(intensity: float = 0.5) -> None:
    """The examples' ambient light: white × 0.5, Ia = 0.5."""
    settings = bpy.context.scene.shading_models
    settings.ambient_color = (1.0, 1.0, 1.0)
    settings.ambient_intensity = intensity


def example_material(**changes):
    """The examples' material: ka 0.2, kd 0.6, ks 0.4, n 10, Phong, Od (0.8, 0.4, 0.2), Os white."""
    values = {"ka": 0.2, "kd": 0.6, "ks": 0.4, "shininess": 10, **changes}
    return scenes.material("Example", diffuse_color=(0.8, 0.4, 0.2), specular_color=(1.0, 1.0, 1.0),
                           specular_model="PHONG", **values)


@pytest.fixture
def example():
    scene = bpy.context.scene
    white_ambient()
    scene.shading_models.attenuation = (1.0, 0.0, 0.04)  # f_att(5) = 1/(1 + 0.04·25) = 0.5
    obj = fold()
    mat = example_material()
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


# --- worked examples 2 and 3: one interior point of one triangle ------------------------
#
# The octahedron's face P0 = (1, 0, 0), P1 = (0, 1, 0), P2 = (0, 0, 1); a sun along
# L = (2, 1, 2)/3; an orthographic camera with V = L; the example material; Ia = 0.5. The
# face's UVs are (0, 0), (½, 0), (0, ½), so P (weights ½, ¼, ¼) lies at UV (⅛, ⅛): the
# centre of texel (2, 2) of a 20 × 20 image.

GOURAUD_AT_P = (0.36, 0.18, 0.09)  # 0.45·Od
PHONG_AT_P = (0.588838, 0.320219, 0.185909)
FAST_PHONG_AT_P = (0.582300, 0.314246, 0.180220)  # the method alone
TEXEL, SIZE = 2, 20
DIRECTION = (2 / 3, 1 / 3, 2 / 3)


def octahedron():
    """The octahedron, its example face first with the UVs above; the other seven faces'
    UVs are small triangles in a row above, clear of the first."""
    corners = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (-1, 0, 0), (0, -1, 0), (0, 0, -1)]
    faces = [(0, 1, 2), (1, 3, 2), (3, 4, 2), (4, 0, 2), (1, 0, 5), (3, 1, 5), (4, 3, 5), (0, 4, 5)]
    mesh = bpy.data.meshes.new("Octahedron")
    mesh.from_pydata(corners, [], faces)
    uv = mesh.uv_layers.new(name="UVMap")
    for polygon in mesh.polygons:
        if polygon.index == 0:
            places = ((0.0, 0.0), (0.5, 0.0), (0.0, 0.5))
        else:
            left = 0.1 * polygon.index
            places = ((left, 0.7), (left + 0.05, 0.7), (left, 0.75))
        for corner, place in zip(polygon.loop_indices, places, strict=True):
            uv.data[corner].uv = place
    obj = bpy.data.objects.new("Octahedron", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


@pytest.fixture
def triangle():
    white_ambient()
    obj = octahedron()
    obj.data.materials.append(example_material())
    scenes.sun(DIRECTION)
    scenes.camera(tuple(8 * c for c in DIRECTION), ortho=True)
    scenes.update()
    select_only(obj)
    return obj


def texel_at_p(model: str, **options) -> np.ndarray:
    name = f"Example {model} {options}"
    assert bpy.ops.shading_models.bake(model=model, target="IMAGE", name=name, width=SIZE, height=SIZE, margin=0,
                                       float_image=True, **options) == {"FINISHED"}
    return scenes.image_pixels(name).reshape(SIZE, SIZE, 4)[TEXEL, TEXEL]


def test_gouraud_and_phong_at_an_interior_point_are_the_docs(triangle):
    gouraud, phong = texel_at_p("GOURAUD"), texel_at_p("PHONG")
    np.testing.assert_allclose(gouraud[:3], GOURAUD_AT_P, atol=1e-6, rtol=0)
    np.testing.assert_allclose(phong[:3], PHONG_AT_P, atol=1e-6, rtol=0)
    assert gouraud[3] == phong[3] == 1.0


def test_fast_phong_on_the_triangle_is_the_docs_and_falls_back_to_phong_by_default(triangle, capfd):
    np.testing.assert_allclose(texel_at_p("FAST_PHONG", fast_phong_tolerance=1e6)[:3], FAST_PHONG_AT_P,
                               atol=1e-6, rtol=0)
    capfd.readouterr()
    default = texel_at_p("FAST_PHONG")  # the error (1.7/255 in red) exceeds 1/255: exact Phong
    assert "8 of 8 triangles (100.0%) shaded by exact Phong" in capfd.readouterr().out
    np.testing.assert_allclose(default[:3], PHONG_AT_P, atol=1e-6, rtol=0)


# --- the sum of the terms ------------------------------------------------------------------


def test_the_three_terms_alone_add_up_to_the_full_bake():
    """terms.png's claim: each term baked alone (the other coefficients 0) adds up to the bake
    with all three, at every vertex of a sphere under a sun and a perspective camera."""
    white_ambient()
    obj = scenes.uv_sphere(segments=32, rings=16)
    mat = example_material()
    obj.data.materials.append(mat)
    scenes.sun((-0.55, -1.0, 0.6))
    scenes.camera((0, -6, 1))
    scenes.update()
    select_only(obj)
    terms = {"Ambient": {"kd": 0.0, "ks": 0.0}, "Diffuse": {"ka": 0.0, "ks": 0.0}, "Specular": {"ka": 0.0, "kd": 0.0},
             "Sum": {}}
    baked = {}
    for name, zero in terms.items():
        for key, value in {"ka": 0.2, "kd": 0.6, "ks": 0.4, **zero}.items():
            setattr(mat.shading_models, key, value)
        assert bpy.ops.shading_models.bake(model="GOURAUD", name=name) == {"FINISHED"}
        baked[name] = colors(obj.data, name)[:, :3]
    assert all(baked[name].max() > 0.05 for name in terms)  # each term shows somewhere
    np.testing.assert_allclose(baked["Ambient"] + baked["Diffuse"] + baked["Specular"], baked["Sum"], atol=2e-6, rtol=0)


# --- the classroom scene -----------------------------------------------------------------

TOOLS = Path(__file__).resolve().parents[2] / "tools"


@pytest.mark.slow
def test_the_classroom_scene_opens_with_bakes_equal_to_fresh_ones_and_live_ready(tmp_path, extension):
    """make lesson's script writes the .blend; a fresh Blender opens it and bakes every object
    again (tests/integration/lesson_check.py)."""
    env = {**os.environ, "SHADING_MODELS_ZIP": str(extension.zip_path)}
    path = tmp_path / "lesson.blend"
    made = subprocess.run([sys.executable, str(TOOLS / "lesson.py"), str(path)], env=env, capture_output=True,
                          text=True, timeout=600, check=False)
    assert made.returncode == 0, made.stderr[-2000:]
    checked = subprocess.run([sys.executable, str(Path(__file__).with_name("lesson_check.py")), str(path)], env=env,
                             capture_output=True, text=True, timeout=600, check=False)
    assert checked.returncode == 0, checked.stderr[-2000:]
    [line] = [line for line in checked.stdout.splitlines() if line.startswith("RESULT ")]
    result = json.loads(line.removeprefix("RESULT "))
    assert sorted(result["images"]) == ["Fast Phong", "Flat", "Gouraud", "Phong"]
    for name, image in result["images"].items():
        assert image["done"] == ["FINISHED"], name
        assert image["covered"] > 100_000, name  # the sphere's UVs cover most of the 512² image
        assert image["difference"] == 0.0, (name, image["difference"])
    # The fast Phong sphere is the method's own (a stranger found it Phong's to the last bit
    # with the default tolerance, which shades 75 % of its triangles by exact Phong).
    assert result["fast_phong_against_phong"] > 2 / 255, result["fast_phong_against_phong"]
    assert result["material"] == ["Lesson", pytest.approx(0.2), pytest.approx(0.6), pytest.approx(0.4), 10.0]
    assert result["selected"] == ["Live"] and result["sidebar"] == ["GOURAUD", "Live", "VERTEX_COLORS"]
    assert result["live_saved"] == 0.0
    assert result["live_on"] == ["FINISHED"] and result["live_update"] == ["FINISHED"]
    assert result["live_changed"] > 0.05  # ks 0.4 → 0.8 doubles the highlight
    assert result["live_rebaked"] == 0.0
