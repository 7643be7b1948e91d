"""``shading_models.bake(target='IMAGE')``: texels, margins, files, errors; and Cycles agrees."""

import math
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from scenes import reference_color, select_only

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))  # pure numpy, shared with the unit tests
from margin_reference import hand_margin  # noqa: E402

# Every image these tests make must survive saving the .blend and opening it again.
pytestmark = pytest.mark.usefixtures("survives_reopen")


def pixels(image):
    buffer = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(buffer)
    return buffer.reshape(image.size[1], image.size[0], 4)


def quad(name="Quad", uv_scale=1.0, location=(0, 0, 0)):
    """A 2×2 quad in z = 0 whose UVs map x, y ∈ [−1, 1] onto [0, uv_scale]."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    for loop in mesh.loops:
        co = mesh.vertices[loop.vertex_index].co
        uv.data[loop.index].uv = ((co.x + 1) / 2 * uv_scale, (co.y + 1) / 2 * uv_scale)
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    return obj


def bake(**options):
    return bpy.ops.shading_models.bake(target="IMAGE", **options)


def test_phong_texels_match_the_spec_at_their_centres_and_uncovered_texels_stay_clear():
    plane = quad(uv_scale=0.5)
    plane.data.materials.append(scenes.material("Shiny", ka=0.1, kd=0.7, ks=0.5, shininess=16))
    scenes.point_light((0.3, -0.2, 1.5))
    scenes.camera((0.5, -2, 3))
    bpy.context.scene.shading_models.attenuation = (1, 0.2, 0.1)
    select_only(plane)
    assert bake(model="PHONG", resolution=64, margin=2) == {"FINISHED"}
    image = bpy.data.images["Phong_Quad"]  # no name given: '<Model>_<object>', whatever the selection
    assert tuple(image.size) == (64, 64) and image.is_float and image.colorspace_settings.name == "Linear Rec.709"
    got = pixels(image)
    # Covered: the UV square [0, 0.5]² = texels 0..31; margin: 2 more in a diamond (Blender's
    # Extend margin: at the square's corner, texels within city-block distance 2); the rest clear.
    j, i = np.mgrid[:64, :64]
    outside = np.maximum(i - 31, 0) + np.maximum(j - 31, 0)
    assert np.all(got[:32, :32, 3] == 1) and np.all(got[..., 3][outside <= 2] == 1)
    assert np.all(got[..., 3][outside > 2] == 0)
    assert np.all(got[35:, :, :] == 0) and np.all(got[:, 35:, :] == 0)
    scene = bpy.context.scene
    for j, i in [(0, 0), (5, 20), (31, 31), (16, 3)]:
        point = Vector(((i + 0.5) / 32 * 2 - 1, (j + 0.5) / 32 * 2 - 1, 0))
        expected = reference_color(scene, plane.data.materials[0], point, Vector((0, 0, 1)))
        np.testing.assert_allclose(got[j, i, :3], expected, rtol=1e-5, atol=1e-6)


def test_the_margin_extends_the_covered_colours_ring_by_ring():
    # The margin's colours, not only its coverage: a triangle's texels with a gradient across
    # them (Phong under a close light), then 3 rings of margin, against the loops above.
    mesh = bpy.data.meshes.new("Wedge")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0.3), (-0.2, 1, 0)], [], [(0, 1, 2)])
    uv = mesh.uv_layers.new(name="UVMap")
    for loop, corner in zip(mesh.loops, [(0.2, 0.15), (0.85, 0.3), (0.35, 0.8)], strict=True):
        uv.data[loop.index].uv = corner
    wedge = bpy.data.objects.new("Wedge", mesh)
    bpy.context.scene.collection.objects.link(wedge)
    wedge.data.materials.append(scenes.material("Graded", ka=0.1, kd=0.8, ks=0.4, shininess=8,
                                                diffuse_color=(0.9, 0.5, 0.2)))
    scenes.point_light((0.5, -0.6, 1.0))
    scenes.camera((0.0, -2.0, 2.5))
    select_only(wedge)
    assert bake(model="PHONG", resolution=32, margin=0, name="Bare") == {"FINISHED"}
    assert bake(model="PHONG", resolution=32, margin=3, name="Margin") == {"FINISHED"}
    bare, grown = pixels(bpy.data.images["Bare"]), pixels(bpy.data.images["Margin"])
    covered = bare[..., 3] > 0
    assert covered.sum() > 100 and np.ptp(bare[covered, 0]) > 0.1, "a gradient across the covered texels"
    np.testing.assert_array_equal(grown[covered], bare[covered])
    expected = hand_margin(bare, 3)
    ring = (expected[..., 3] > 0) & ~covered
    assert ring.sum() > 100
    np.testing.assert_array_equal(grown[..., 3] > 0, expected[..., 3] > 0)
    np.testing.assert_allclose(grown[ring], expected[ring], rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("model", ["FLAT", "GOURAUD", "PHONG", "FAST_PHONG"])
def test_every_model_bakes_a_uv_sphere(model):
    sphere = scenes.uv_sphere(segments=32, rings=16)
    scenes.sun((0.4, -0.6, 1))
    scenes.camera()
    select_only(sphere)
    assert bake(model=model, resolution=128) == {"FINISHED"}
    got = pixels(bpy.data.images[{"FAST_PHONG": "Fast Phong"}.get(model, model.title()) + "_Sphere"])
    assert np.all(np.isfinite(got)) and got[..., 3].min() == 1.0  # the sphere's UVs fill the square
    assert got[..., :3].max() > 0.5


def test_8_bit_images_hold_srgb_encoded_values():
    plane = quad()
    plane.data.materials.append(scenes.material("Matte", ka=0.0, kd=0.5, ks=0.0, diffuse_color=(1, 1, 1)))
    scenes.sun((0, 0, 1))
    select_only(plane)
    assert bake(model="FLAT", resolution=64, float_image=False, name="Bytes") == {"FINISHED"}
    image = bpy.data.images["Bytes"]
    assert not image.is_float and image.colorspace_settings.name == "sRGB"
    encoded = 1.055 * 0.5 ** (1 / 2.4) - 0.055
    np.testing.assert_allclose(pixels(image)[..., 0], encoded, atol=0.5 / 255 + 1e-6)


def test_an_existing_image_is_overwritten_in_place_and_resized_and_others_are_untouched():
    plane = quad()
    scenes.sun((0, 0, 1))
    scenes.camera()
    select_only(plane)
    image = bpy.data.images.new("Target", 32, 32, float_buffer=True)
    other = bpy.data.images.new("Other", 16, 16, float_buffer=True)
    before = pixels(other).copy()
    assert bake(model="GOURAUD", name="Target", resolution=64) == {"FINISHED"}
    assert bpy.data.images["Target"] == image and tuple(image.size) == (64, 64)
    np.testing.assert_array_equal(pixels(other), before)


def test_several_objects_get_an_image_each_or_share_one():
    left, right = quad("Left", uv_scale=0.5), quad("Right", uv_scale=0.5, location=(3, 0, 0))
    for mesh in (right.data,):  # move the right quad's UVs to the other half of the square
        for item in mesh.uv_layers["UVMap"].data:
            item.uv = (item.uv[0] + 0.5, item.uv[1] + 0.5)
    scenes.sun((0, 0, 1))
    scenes.camera()
    select_only(left, right)
    assert bake(model="FLAT", resolution=64, margin=0) == {"FINISHED"}
    assert {"Flat_Left", "Flat_Right"} <= set(bpy.data.images.keys())
    assert bake(model="FLAT", resolution=64, margin=0, shared=True, name="Atlas") == {"FINISHED"}
    alpha = pixels(bpy.data.images["Atlas"])[..., 3]
    assert alpha[:32, :32].min() == 1 and alpha[32:, 32:].min() == 1 and alpha[:32, 32:].max() == 0


def test_saved_files_are_written_through_openimageio_and_the_image_points_at_them(tmp_path, addon_module):
    import importlib

    files = importlib.import_module(addon_module.__name__ + ".addon.blender.files")
    plane = quad()
    scenes.point_light((0, 0, 1))
    scenes.camera()
    select_only(plane)
    assert bake(model="PHONG", resolution=64, name="InMemory") == {"FINISHED"}
    baked = pixels(bpy.data.images["InMemory"])
    tolerance = {"FLOAT": 1e-7, "16": 1e-4, "DEFAULT": 5e-3}  # the TIFF default is 8-bit sRGB
    for name, depth in (("bake.exr", "FLOAT"), ("bake.png", "16"), ("folder with space/é bake.tif", "DEFAULT")):
        path = tmp_path / name
        path.parent.mkdir(exist_ok=True)
        assert bake(model="PHONG", resolution=64, name="Saved", filepath=str(path), file_depth=depth) == {"FINISHED"}
        image = bpy.data.images["Saved"]
        assert image.source == "FILE" and bpy.path.abspath(image.filepath) == str(path)
        np.testing.assert_allclose(files.read_pixels(path), baked, atol=tolerance[depth])
        assert not [p for p in path.parent.iterdir() if p.name.startswith(".")], "no temporary file is left"


def test_bad_input_is_refused_before_anything_is_written(tmp_path):
    no_uv = bpy.data.objects.new("NoUV", bpy.data.meshes.new("NoUV"))
    no_uv.data.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    bpy.context.scene.collection.objects.link(no_uv)
    scenes.sun()
    scenes.camera()
    select_only(no_uv)
    with pytest.raises(RuntimeError, match="'NoUV' has no UV map"):
        bake()
    plane = quad()
    select_only(plane)
    with pytest.raises(RuntimeError, match="needs about .* GiB"):
        bake(resolution=16384)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(RuntimeError, match="is a file, not a folder"):
        bake(filepath=str(tmp_path / "a_file" / "x.png"))
    with pytest.raises(RuntimeError, match="unknown image extension"):
        bake(filepath=str(tmp_path / "x.jpeg"))
    assert not bpy.data.images


def test_degenerate_uv_triangles_are_skipped_and_counted(capfd):
    plane = scenes.uv_plane(cuts=2)  # 4 quads
    for item in plane.data.uv_layers["UVMap"].data[:4]:
        item.uv = (0.5, 0.5)  # the first quad's corners at one point: no UV area (a UV map with none is an error)
    scenes.sun()
    scenes.camera()
    select_only(plane)
    assert bake(resolution=64) == {"FINISHED"}
    assert "skipped 2 triangles with no area in the UV map" in capfd.readouterr().out


def test_phong_image_bake_equals_pi_times_cycles_diffuse_direct():
    """Cycles' DIFFUSE/DIRECT pass under a sun of strength 1 is cosθ/π, sampled at texel
    centres with the mesh's interpolated normals: with ka = ks = 0, kd = 1 and white, our
    PHONG bake with the mesh's normals must be π times it."""
    sphere = scenes.uv_sphere(segments=48, rings=24)
    material = scenes.cycles_white(sphere)
    sun = scenes.sun((0.3, -0.5, 0.8))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    select_only(sphere)
    size = 256
    assert bake(model="PHONG", normal_source="MESH", resolution=size, margin=0) == {"FINISHED"}
    ours = pixels(bpy.data.images["Phong_Sphere"])

    target = bpy.data.images.new("Cycles", size, size, float_buffer=True)
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = target
    material.node_tree.nodes.active = node
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.render.bake.margin = 0
    assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES") == {"FINISHED"}
    cycles = pixels(target)
    both = (ours[..., 3] == 1) & (cycles[..., 3] == 1)
    assert both.mean() > 0.9
    difference = np.abs(ours[..., 0][both] - math.pi * cycles[..., 0][both])
    median, p99 = np.median(difference), np.percentile(difference, 99)
    print(f"PHONG vs pi x Cycles DIFFUSE/DIRECT over {both.sum()} texels: median {median:.2e}, 99th percentile {p99:.2e}")
    assert median < 1e-4 and p99 < 1e-3


def test_preview_material_shows_the_baked_image_in_renders(tmp_path, addon_module):
    import importlib

    plane = quad()
    plane.data.materials.append(scenes.material("Own", ka=0.1, kd=0.8, ks=0.0))
    scenes.point_light((0.5, 0.2, 1.0))
    scenes.camera((0, 0, 5), ortho=True)
    bpy.context.scene.camera.data.ortho_scale = 2.0  # the quad fills the view
    select_only(plane)
    size = 64
    assert bake(model="PHONG", resolution=size, preview_material=True, margin=0) == {"FINISHED"}
    slot = plane.material_slots[0]
    assert slot.link == "OBJECT" and slot.material.name == "Shading Models Preview: Phong_Quad"
    assert list(plane.data.materials)[0].name == "Own"
    texture = pixels(bpy.data.images["Phong_Quad"])
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01  # one ray through each pixel centre, no reconstruction blur
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(tmp_path / "render.exr")
    bpy.ops.render.render(write_still=True)
    oiio = importlib.import_module(f"{addon_module.__name__}.addon.blender.oiio").open_image_io()
    render = oiio.ImageBuf(str(tmp_path / "render.exr")).get_pixels(oiio.FLOAT)[::-1]  # files are top row first
    np.testing.assert_allclose(render[..., :3], texture[..., :3], atol=2e-3)


def test_cancelling_a_bake_midway_leaves_the_image_as_it_was(addon_module):
    import importlib

    image = importlib.import_module(addon_module.__name__ + ".addon.targets.image")
    surface = importlib.import_module(addon_module.__name__ + ".addon.surface")
    sphere = scenes.uv_sphere(segments=64, rings=32)
    scenes.sun()
    scenes.camera()
    existing = bpy.data.images.new("Phong_Sphere", 1024, 1024, float_buffer=True)
    existing.pixels.foreach_set(np.full(1024 * 1024 * 4, 0.25, np.float32))
    inputs = surface.gather(bpy.context, [sphere])
    options = image.ImageOptions(model="PHONG", resolution=1024)
    steps = image.TARGET.steps(inputs, options)
    fractions = [next(steps), next(steps)]  # the UI advances one slice per timer event
    assert 0 < fractions[0] <= fractions[1] < 1
    steps.close()  # Esc
    np.testing.assert_array_equal(pixels(existing), 0.25)
    finished = list(image.TARGET.steps(inputs, options))
    assert finished[-1] == 1.0 and pixels(existing)[..., 3].min() == 1.0


def test_image_names_may_be_as_long_as_blender_keeps_them():
    # Blender 5 keeps 255 bytes of a datablock's name, 4.5 keeps 63: the default name
    # '<Model>_<object>' of a 60-character object is 66 bytes.
    obj = scenes.uv_sphere(name="O" * 60, segments=8, rings=4)
    scenes.sun()
    scenes.camera()
    select_only(obj)
    if bpy.app.version >= (5, 0, 0):
        assert bpy.ops.shading_models.bake(target="IMAGE", model="FLAT", resolution=64) == {"FINISHED"}
        assert f"Flat_{obj.name}" in bpy.data.images
    else:
        with pytest.raises(RuntimeError, match="is 65 bytes long: Blender's names hold 63 bytes at most"):
            bpy.ops.shading_models.bake(target="IMAGE", model="FLAT", resolution=64)
