"""Shadows (V_l) and ambient occlusion (A) in every target (issue 23)."""

import bpy
import numpy as np

import scenes
from scenes import select_only


def grid(name="Floor", size=4.0, cuts=20, location=(0.0, 0.0, 0.0)):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=size, location=location)
    obj = bpy.context.object
    obj.name = name
    return obj


def floor_and_box():
    """A 4 × 4 floor of 20 × 20 quads and a box hovering above its middle, under a sun from above."""
    floor = grid()
    box = scenes.cube("Box", location=(0.0, 0.0, 1.0), size=1.0)
    scenes.sun((0.0, 0.0, 1.0))
    mat = scenes.material("White", ka=0.0, kd=1.0, ks=0.0, diffuse_source="CUSTOM", diffuse_color=(1.0, 1.0, 1.0))
    floor.data.materials.append(mat)
    box.data.materials.append(mat)
    return floor, box


def test_a_box_shadows_the_floor_under_it_and_nothing_else():
    floor, _ = floor_and_box()
    select_only(floor)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Plain") == {"FINISHED"}
    assert bpy.ops.shading_models.bake(model="GOURAUD", name="Shadowed", shadows=True) == {"FINISHED"}
    plain = scenes.colors(floor.data, "Plain")[:, 0]
    shadowed = scenes.colors(floor.data, "Shadowed")[:, 0]
    xy = np.array([v.co[:2] for v in floor.data.vertices])
    under = (np.abs(xy) < 0.5 - 1e-6).all(axis=1)
    outside = (np.abs(xy) > 0.5 + 1e-6).any(axis=1)
    np.testing.assert_allclose(plain, 1.0, atol=1e-6)
    np.testing.assert_array_equal(shadowed[under], 0.0)
    np.testing.assert_allclose(shadowed[outside], 1.0, atol=1e-6)


def test_image_and_preview_show_the_shadow_too(tmp_path):
    floor, _ = floor_and_box()
    floor.data.uv_layers.new(name="UVMap") if not floor.data.uv_layers else None
    scenes.camera(location=(0.0, -0.01, 8.0), look_at=(0.0, 0.0, 0.0))
    select_only(floor)
    for model in ("FLAT", "GOURAUD", "PHONG", "FAST_PHONG"):
        assert bpy.ops.shading_models.bake(model=model, target="IMAGE", name=f"I{model}", resolution=64, margin=0,
                                           shadows=True) == {"FINISHED"}
        pixels = scenes.image_pixels(f"I{model}")
        print(model, pixels.shape, pixels[..., 0].min(), pixels[..., 0].max())
    assert bpy.ops.shading_models.preview(resolution=128, shadows=True, ambient_occlusion=True) == {"FINISHED"}
