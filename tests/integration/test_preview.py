"""``shading_models.preview``: pixels through the scene camera, the same models as bakes."""

import importlib

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from scenes import reference_color, select_only


def plane(size=1.0, z=0.0, name="Plane"):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(-size, -size, z), (size, -size, z), (size, size, z), (-size, size, z)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def square_render():
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1


def previewer(addon_module):
    preview = importlib.import_module(addon_module.__name__ + ".addon.targets.preview")
    base = importlib.import_module(addon_module.__name__ + ".addon.targets.base")
    surface = importlib.import_module(addon_module.__name__ + ".addon.surface")

    def run(objects, models, extras=(), resolution=64, samples=1, **options):
        """The preview's result; one sample per pixel unless asked: the values at pixel centres."""
        options = preview.PreviewOptions(
            models=tuple(models), extras=tuple(extras), resolution=resolution, samples=samples, **options
        )
        return base.finish(preview.render(surface.gather(bpy.context, objects), options))

    return run


def test_phong_pixels_match_the_spec_where_each_pixel_ray_meets_the_surface(addon_module):
    quad = plane()
    quad.data.materials.append(scenes.material("Shiny", ka=0.1, kd=0.6, ks=0.6, shininess=20))
    scenes.point_light((0.3, -0.4, 1.2))
    scenes.camera((0, 0, 5), ortho=True)
    bpy.context.scene.camera.data.ortho_scale = 2.0  # the quad exactly fills the view
    square_render()
    tiles = previewer(addon_module)([quad], {"PHONG"}).tiles
    tile = tiles["PHONG"]
    assert tile.shape == (64, 64, 4) and tile[..., 3].min() == 1.0
    scene = bpy.context.scene
    for j, i in [(0, 0), (10, 50), (63, 63), (32, 7)]:
        point = Vector(((i + 0.5) / 64 * 2 - 1, (j + 0.5) / 64 * 2 - 1, 0))
        expected = reference_color(scene, quad.data.materials[0], point, Vector((0, 0, 1)))
        np.testing.assert_allclose(tile[j, i, :3], expected, rtol=1e-5, atol=1e-6)


def test_the_nearer_object_hides_the_farther_one_through_a_perspective_camera(addon_module):
    back, front = plane(1.0, -1.0, "Back"), plane(0.3, 1.0, "Front")
    back.data.materials.append(scenes.material("Red", ks=0.0, diffuse_color=(1, 0, 0)))
    front.data.materials.append(scenes.material("Blue", ks=0.0, diffuse_color=(0, 0, 1)))
    scenes.sun((0, 0, 1))
    scenes.camera((0, 0, 6))
    square_render()
    tile = previewer(addon_module)([back, front], {"FLAT"}).tiles["FLAT"]
    centre = tile[28:36, 28:36]
    assert np.all(centre[..., 2] > 0.5) and np.all(centre[..., 0] == 0), "the front square covers the centre"
    assert tile[32, 22, 0] > 0.5 and tile[32, 22, 2] == 0, "the back square shows around it"
    assert tile[32, 2, 3] == 0, "and the background is transparent"


def test_extras_mach_bands_are_zero_inside_a_linear_gouraud_face(addon_module):
    quad = plane()
    quad.data.materials.append(scenes.material("Matte", ka=0.0, kd=1.0, ks=0.0))
    scenes.sun((0.2, 0.1, 1))  # a sun on a flat quad: N·L constant, intensity constant
    scenes.camera((0, 0, 5), ortho=True)
    bpy.context.scene.camera.data.ortho_scale = 2.0
    square_render()
    result = previewer(addon_module)([quad], {"GOURAUD", "PHONG"}, {"MACH_BANDS", "DIFFERENCE"})
    assert set(result.tiles) >= {"GOURAUD", "PHONG"}
    height, width = result.sheet.shape[:2]
    assert width > 4 * 64 and 64 < height < 2 * 64  # one row: two models, two extras
    np.testing.assert_allclose(result.tiles["PHONG"], result.tiles["GOURAUD"], atol=1e-6)
    preview = importlib.import_module(addon_module.__name__ + ".addon.shading.maps")
    bands, covered = preview.mach_bands(result.tiles["GOURAUD"])
    assert covered.min() == 1 and bands.max() < 1e-5


def test_mach_bands_light_up_along_the_edges_of_a_gouraud_sphere(addon_module):
    sphere = scenes.uv_sphere(segments=12, rings=6)
    sphere.data.materials.append(scenes.material("Matte", ka=0.0, kd=1.0, ks=0.0))
    scenes.point_light((1, -2, 2))
    scenes.camera((0, -5, 0), ortho=True)  # orthographic: Gouraud is linear in the image inside a triangle
    bpy.context.scene.camera.data.ortho_scale = 2.2
    square_render()
    tiles = previewer(addon_module)([sphere], {"GOURAUD", "PHONG"}, resolution=128).tiles
    preview = importlib.import_module(addon_module.__name__ + ".addon.shading.maps")
    gouraud, inner = preview.mach_bands(tiles["GOURAUD"])
    phong, _ = preview.mach_bands(tiles["PHONG"])
    inside = inner > 0
    # Gouraud: zero inside each triangle, spikes along the edges; Phong: curved everywhere.
    assert np.median(gouraud[inside]) < 1e-5
    assert np.mean(gouraud[inside] > 1e-3) > 0.05
    assert np.median(phong[inside]) > 10 * np.median(gouraud[inside]) + 1e-5


def test_the_operator_makes_the_sheet_image_and_saves_it(tmp_path, addon_module):
    sphere = scenes.uv_sphere()
    scenes.sun()
    scenes.camera()
    square_render()
    select_only(sphere)
    path = tmp_path / "sheet.png"
    assert bpy.ops.shading_models.preview(resolution=64, extras={"FAST_PHONG_ERROR"}, filepath=str(path)) == {"FINISHED"}
    image = bpy.data.images["Shading Models Preview"]
    files = importlib.import_module(addon_module.__name__ + ".addon.blender.files")
    assert path.is_file() and files.read_pixels(path).shape[:2] == (image.size[1], image.size[0])


@pytest.mark.parametrize("lit", [False, True])
def test_preview_without_a_camera_says_so(lit):
    """Lit or not, the reason is the camera the preview looks through: not the specular term
    that a bake without a camera is refused for (setting ks to 0 would not help)."""
    sphere = scenes.uv_sphere()
    if lit:
        scenes.sun()
    select_only(sphere)
    with pytest.raises(RuntimeError, match="The preview looks through the scene camera: add a camera") as error:
        bpy.ops.shading_models.preview(resolution=64)
    assert "specular" not in str(error.value)


def test_objects_all_behind_the_camera_give_a_warning_not_a_silent_empty_sheet(capfd):
    ball = scenes.uv_sphere(location=(0, 4, 0))
    scenes.sun()
    scenes.camera(location=(0, 0, 0), look_at=(0, -1, 0))  # looking away from the ball
    select_only(ball)
    capfd.readouterr()
    for framing in ("CAMERA", "FIT"):
        assert bpy.ops.shading_models.preview(models={"GOURAUD"}, resolution=64, samples="1", framing=framing) == {
            "FINISHED"
        }
        assert "None of the selected objects is in the camera's view: the tiles are empty" in capfd.readouterr().out
