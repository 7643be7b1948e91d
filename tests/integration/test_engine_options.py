"""Bake options for game engines: ``light_only`` (Od = Os = 1) and ``scale`` (values
multiplied before they are stored), with the report of what 8 bits cost."""

import bpy
import numpy as np
import pytest

import scenes
from scenes import colors, select_only

# Every image these tests make must survive saving the .blend and opening it again.
pytestmark = pytest.mark.usefixtures("survives_reopen")


def lit_sphere(diffuse=(0.2, 0.4, 0.6), specular=(0.5, 0.25, 1.0)):
    sphere = scenes.uv_sphere()
    material = scenes.material("Coloured", ka=0.2, kd=0.7, ks=0.4, shininess=12, diffuse_color=diffuse, specular_color=specular)
    sphere.data.materials.append(material)
    scenes.point_light((1.5, -1.0, 2.0))
    scenes.camera()
    select_only(sphere)
    return sphere, material


def test_light_only_is_the_equation_with_white_colours():
    sphere, material = lit_sphere()
    assert bpy.ops.shading_models.bake(name="Light", light_only=True) == {"FINISHED"}
    material.shading_models.diffuse_color = material.shading_models.specular_color = (1.0, 1.0, 1.0)
    assert bpy.ops.shading_models.bake(name="White") == {"FINISHED"}
    np.testing.assert_array_equal(colors(sphere.data, "Light"), colors(sphere.data, "White"))
    assert not np.allclose(colors(sphere.data, "Light")[:, 0], colors(sphere.data, "Light")[:, 2] * 0.2 / 0.6)


def test_light_only_in_the_preview_and_the_image_bake():
    sphere, material = lit_sphere()
    assert bpy.ops.shading_models.preview(resolution=64, models={"PHONG"}, light_only=True) == {"FINISHED"}
    light = np.array(bpy.data.images["Shading Models Preview"].pixels[:])
    assert bpy.ops.shading_models.bake(target="IMAGE", name="LightTex", resolution=64, light_only=True) == {"FINISHED"}
    texture = np.array(bpy.data.images["LightTex"].pixels[:])
    material.shading_models.diffuse_color = material.shading_models.specular_color = (1.0, 1.0, 1.0)
    assert bpy.ops.shading_models.preview(resolution=64, models={"PHONG"}) == {"FINISHED"}
    np.testing.assert_array_equal(np.array(bpy.data.images["Shading Models Preview"].pixels[:]), light)
    assert bpy.ops.shading_models.bake(target="IMAGE", name="WhiteTex", resolution=64) == {"FINISHED"}
    np.testing.assert_array_equal(np.array(bpy.data.images["WhiteTex"].pixels[:]), texture)


def test_scale_multiplies_the_stored_values_and_8_bits_say_what_they_clip(capfd):
    sphere, _ = lit_sphere()
    assert bpy.ops.shading_models.bake(name="One") == {"FINISHED"}
    assert bpy.ops.shading_models.bake(name="Half", scale=0.5) == {"FINISHED"}
    np.testing.assert_allclose(colors(sphere.data, "Half")[:, :3], 0.5 * colors(sphere.data, "One")[:, :3], rtol=1e-6)
    capfd.readouterr()
    assert bpy.ops.shading_models.bake(name="Bytes", scale=4.0, color_type="BYTE_COLOR") == {"FINISHED"}
    out = capfd.readouterr().out
    values = 4.0 * colors(sphere.data, "One")[:, :3]
    share = 100 * np.count_nonzero(values > 1.0) / values.size
    assert share > 5, "the test's scale clips a good share of the values"
    assert f"8-bit: {share:.2f} % of values clipped to 0–1" in out
    stored = colors(sphere.data, "Bytes")[:, :3]
    np.testing.assert_allclose(stored, np.clip(values, 0, 1), atol=0.02)
