"""The preview's camera: Blender's own projection, the near plane, antialiasing, framing,
and heat maps scaled per object.

Expectations come from Blender (``world_to_camera_view``, ``Object.calc_matrix_camera``,
``Camera.view_frame``) and from the spec's equation written out (``scenes.reference_color``).
"""

import importlib
import itertools

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import scenes
from scenes import reference_color, select_only
from sheets import object_view, sheet_tile, tile_size

KINDS = ("PERSP", "ORTHO")
FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
RESOLUTIONS = ((1920, 1080), (1080, 1920))  # landscape, portrait
SHIFTS = ((0.0, 0.0), (0.2, -0.1))
ASPECTS = ((1.0, 1.0), (2.0, 1.0), (1.0, 3.0))  # pixel aspect x, y


def set_up_camera(kind="PERSP", fit="AUTO", resolution=(100, 100), shift=(0.0, 0.0), aspect=(1.0, 1.0)):
    obj = bpy.context.scene.camera or scenes.camera((0.4, -6.0, 1.5), look_at=(0.2, 0.0, 0.3))
    data = obj.data
    data.type, data.sensor_fit = kind, fit
    data.lens, data.sensor_width, data.sensor_height, data.ortho_scale = 50.0, 36.0, 24.0, 7.0
    data.shift_x, data.shift_y = shift
    render = bpy.context.scene.render
    render.resolution_x, render.resolution_y = resolution
    render.pixel_aspect_x, render.pixel_aspect_y = aspect
    bpy.context.view_layer.update()
    return obj


def frame_point(obj, u, v, depth):
    """The world point Blender's own view frame puts at image (u, v), ``depth`` in front of the camera."""
    scene = bpy.context.scene
    top_right, bottom_right, bottom_left, top_left = obj.data.view_frame(scene=scene)
    local = bottom_left + u * (bottom_right - bottom_left) + v * (top_left - bottom_left)
    if obj.data.type == "ORTHO":
        local.z = -depth
    else:
        local = local * (depth / -local.z)
    return obj.matrix_world.normalized() @ local


def camera_axes(obj):
    """World-space unit right, up and backward axes of the camera."""
    m = obj.matrix_world.normalized().to_3x3()
    return m.col[0], m.col[1], m.col[2]


# --- the projection ---------------------------------------------------------------------------------


def test_the_projection_is_blenders_for_every_camera_setting(addon_module):
    """Every type × sensor fit × orientation × shift × pixel aspect, a scaled camera object:
    image positions equal ``world_to_camera_view`` and the window matrix ``calc_matrix_camera``."""
    preview = importlib.import_module(addon_module.__name__ + ".addon.targets.preview")
    scene = bpy.context.scene
    rng = np.random.default_rng(7)
    obj = set_up_camera()
    obj.scale = (1.5, 0.7, 2.0)  # Blender looks through the camera's axes, not its scale
    worst_position = worst_matrix = 0.0
    for kind, fit, resolution, shift, aspect in itertools.product(KINDS, FITS, RESOLUTIONS, SHIFTS, ASPECTS):
        set_up_camera(kind, fit, resolution, shift, aspect)
        uvd = np.column_stack([rng.uniform(-0.2, 1.2, (40, 2)), rng.uniform(0.5, 30.0, 40)])
        points = np.array([frame_point(obj, *map(float, p)) for p in uvd])
        expected = np.array([world_to_camera_view(scene, obj, Vector(p)) for p in points])
        depsgraph = bpy.context.evaluated_depsgraph_get()
        cam = preview.camera(scene, depsgraph, 300)
        uv, depth = cam.project(points)
        np.testing.assert_allclose(depth, expected[:, 2], rtol=1e-5)
        worst_position = max(worst_position, float(np.abs(uv - expected[:, :2]).max()))
        blender = np.array(
            obj.calc_matrix_camera(depsgraph, x=resolution[0], y=resolution[1], scale_x=aspect[0], scale_y=aspect[1])
        )
        worst_matrix = max(worst_matrix, float(np.abs(cam.window_matrix(obj.data.clip_end) - blender).max()))
    assert worst_position < 3e-6  # mathutils computes in float32
    assert worst_matrix < 3e-6


@pytest.mark.parametrize(
    ("kind", "fit", "resolution", "shift", "aspect"),
    [
        ("PERSP", "AUTO", (100, 60), (0.2, 0.0), (1.0, 1.0)),  # the shift's sign
        ("PERSP", "HORIZONTAL", (60, 100), (0.0, 0.0), (1.0, 1.0)),  # a width-fitted portrait
        ("PERSP", "VERTICAL", (100, 60), (-0.1, 0.15), (2.0, 1.0)),
        ("ORTHO", "AUTO", (60, 100), (0.1, -0.2), (1.0, 3.0)),
    ],
)
def test_the_preview_shows_an_object_where_blender_projects_it(addon_module, kind, fit, resolution, shift, aspect):
    obj = set_up_camera(kind, fit, resolution, shift, aspect)
    centre = frame_point(obj, 0.3, 0.7, 5.0)
    right, up, _ = camera_axes(obj)
    r = 0.15
    mesh = bpy.data.meshes.new("Marker")
    corners = [centre + r * (sx * right + sy * up) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    mesh.from_pydata(corners, [], [(0, 1, 2, 3)])
    marker = bpy.data.objects.new("Marker", mesh)
    bpy.context.scene.collection.objects.link(marker)
    scenes.sun((0, -1, 0.2))
    select_only(marker)
    expected = np.array(world_to_camera_view(bpy.context.scene, obj, centre))[:2]
    np.testing.assert_allclose(expected, (0.3, 0.7), atol=1e-5)
    assert bpy.ops.shading_models.preview(models={"FLAT"}, resolution=120, samples="16") == {"FINISHED"}
    width, height = tile_size(120)
    tile = sheet_tile(addon_module, 0, 1, width, height)
    alpha = tile[..., 3]
    j, i = np.mgrid[:height, :width] + 0.5
    assert (alpha > 0).sum() > 20
    # The coverage-weighted centre of the pixels is the marker's centre (it faces the camera: a rectangle on screen).
    centre_shown = [(alpha * i).sum() / alpha.sum() / width, (alpha * j).sum() / alpha.sum() / height]
    np.testing.assert_allclose(centre_shown, expected, atol=0.1 / min(width, height))


# --- the near plane -----------------------------------------------------------------------------------


def test_a_camera_standing_on_a_large_floor_sees_it_lit_as_the_spec_says(addon_module):
    """Both triangles of the floor cross the near plane: they are clipped, not dropped."""
    half = 500.0
    mesh = bpy.data.meshes.new("Floor")
    mesh.from_pydata([(-half, -half, 0), (half, -half, 0), (half, half, 0), (-half, half, 0)], [], [(0, 1, 2, 3)])
    floor = bpy.data.objects.new("Floor", mesh)
    bpy.context.scene.collection.objects.link(floor)
    floor.data.materials.append(scenes.material("Tiles", ka=0.1, kd=0.7, ks=0.4, shininess=16))
    scenes.point_light((0.8, 5.0, 1.5))
    cam = scenes.camera((0.0, 0.0, 1.0), look_at=(0.0, 10.0, 0.6))  # standing, looking a little down
    cam.data.clip_start = 0.1
    render = bpy.context.scene.render
    render.resolution_x, render.resolution_y = 80, 60
    select_only(floor)
    assert bpy.ops.shading_models.preview(models={"PHONG"}, resolution=80, samples="1") == {"FINISHED"}
    tile = sheet_tile(addon_module, 0, 1, 80, 60)
    # Each pixel's ray through Blender's own view frame, met with the floor by hand.
    scene = bpy.context.scene
    top_right, bottom_right, bottom_left, top_left = cam.data.view_frame(scene=scene)
    to_world = cam.matrix_world.normalized()
    eye = to_world.translation
    hits = np.zeros((60, 80), bool)
    checked = 0
    for j in range(60):
        for i in range(80):
            u, v = (i + 0.5) / 80, (j + 0.5) / 60
            local = bottom_left + u * (bottom_right - bottom_left) + v * (top_left - bottom_left)
            direction = to_world.to_3x3() @ local
            if direction.z >= 0:
                continue
            t = -eye.z / direction.z
            point = eye + t * direction
            if t * -local.z < cam.data.clip_start or max(abs(point.x), abs(point.y)) >= half:
                continue
            hits[j, i] = True
            if (i + j) % 5 == 0:
                expected = reference_color(scene, floor.data.materials[0], point, Vector((0, 0, 1)))
                np.testing.assert_allclose(tile[j, i, :3], expected, rtol=2e-4, atol=2e-5)
                checked += 1
    assert hits.sum() > 1000 and checked > 200
    np.testing.assert_array_equal(tile[..., 3] > 0, hits)
    assert np.all(tile[hits, 3] == 1.0)


# --- antialiasing ---------------------------------------------------------------------------------------


def test_silhouettes_get_the_share_of_the_samples_they_cover(addon_module):
    """A square whose edges cut pixels at known places, through the operator's defaults (4 samples)."""
    x0, x1, y0, y1 = -1.03, 0.97, -1.06, 0.98  # 0.7, 0.7, 0.4 and 0.8 of a pixel into their pixels
    mesh = bpy.data.meshes.new("Square")
    mesh.from_pydata([(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)], [], [(0, 1, 2, 3)])
    square = bpy.data.objects.new("Square", mesh)
    bpy.context.scene.collection.objects.link(square)
    square.data.materials.append(scenes.material("Matte", ka=0.2, kd=0.8, ks=0.0, diffuse_color=(0.9, 0.4, 0.1)))
    scenes.sun((0.3, 0.2, 1.0))
    cam = scenes.camera((0.0, 0.0, 5.0), ortho=True)
    cam.data.ortho_scale = 8.0  # 80 pixels: 0.1 each, edges at −4 + 0.1·k
    render = bpy.context.scene.render
    render.resolution_x = render.resolution_y = 100
    select_only(square)
    assert bpy.ops.shading_models.preview(models={"FLAT"}, resolution=80) == {"FINISHED"}
    tile = sheet_tile(addon_module, 0, 1, 80, 80)
    # The rotated grid of four: every sample in its own column and row of the pixel.
    offsets = [(-3 / 8, -1 / 8), (-1 / 8, 3 / 8), (1 / 8, -3 / 8), (3 / 8, 1 / 8)]
    i, j = np.meshgrid(np.arange(80), np.arange(80))
    coverage = np.zeros((80, 80))
    for dx, dy in offsets:
        x, y = -4 + (i + 0.5 + dx) * 0.1, -4 + (j + 0.5 + dy) * 0.1
        coverage += (x0 < x) & (x < x1) & (y0 < y) & (y < y1)
    np.testing.assert_allclose(tile[..., 3], coverage / 4, atol=1e-6)
    assert {0.25, 0.5, 0.75} <= set(np.unique(tile[..., 3]).tolist())
    centroid = Vector(((x0 + x1) / 2, (y0 + y1) / 2, 0))
    expected = reference_color(bpy.context.scene, square.data.materials[0], centroid, Vector((0, 0, 1)))
    covered = tile[..., 3] > 0
    np.testing.assert_allclose(tile[covered, :3], np.broadcast_to(expected, (covered.sum(), 3)), rtol=1e-5)


def test_each_pixel_is_the_mean_of_its_samples(addon_module):
    """Phong on a sphere: a 4-sample pixel is the mean of four 1-sample previews moved by the offsets."""
    sphere = scenes.uv_sphere(segments=16, rings=8)
    scenes.point_light((1.0, -3.0, 2.0))
    scenes.camera((0.0, -5.0, 0.0))
    render = bpy.context.scene.render
    render.resolution_x = render.resolution_y = 100
    select_only(sphere)
    preview = importlib.import_module(addon_module.__name__ + ".addon.targets.preview")
    base = importlib.import_module(addon_module.__name__ + ".addon.targets.base")
    surface = importlib.import_module(addon_module.__name__ + ".addon.surface")
    screen = importlib.import_module(addon_module.__name__ + ".addon.shading.screen")
    inputs = surface.gather(bpy.context, [sphere])
    four = base.finish(preview.render(inputs, preview.PreviewOptions(models=("PHONG",), resolution=48, samples=4)))
    tile = four.tiles["PHONG"]
    cam = preview.camera(inputs.scene, inputs.depsgraph, 48)
    view = object_view(addon_module, sphere, inputs, cam, surface.NormalOptions())
    models = importlib.import_module(addon_module.__name__ + ".addon.shading.models")
    shader = models.MODELS["PHONG"].shader(view.prepared.surface)
    total, count = np.zeros((48 * 48, 3)), np.zeros(48 * 48)
    for dx, dy in [(-3 / 8, -1 / 8), (-1 / 8, 3 / 8), (1 / 8, -3 / 8), (3 / 8, 1 / 8)]:
        moved = object_view(addon_module, sphere, inputs, cam.offset(dx, dy), surface.NormalOptions()).samples
        (front,), _ = screen.nearest([moved])  # the sphere's far side is hidden
        total[moved.pixel[front]] += shader(moved.triangle[front], moved.bary[front])
        count[moved.pixel[front]] += 1
    covered = count > 0
    mean = total[covered] / count[covered, None]
    np.testing.assert_allclose(tile.reshape(-1, 4)[covered, :3], mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(tile.reshape(-1, 4)[:, 3], count / 4)


# --- framing ----------------------------------------------------------------------------------------------


def test_fit_crops_the_view_to_the_selected_objects_and_scales_them_up(addon_module):
    obj = set_up_camera(resolution=(100, 100))
    ball = scenes.uv_sphere(radius=0.25)
    ball.location = frame_point(obj, 0.8, 0.25, 8.0)
    scenes.sun((0.0, -1.0, 0.5))
    select_only(ball)
    bpy.context.view_layer.update()
    scene = bpy.context.scene
    projected = np.array([world_to_camera_view(scene, obj, ball.matrix_world @ v.co)[:2] for v in ball.data.vertices])
    lo, hi = projected.min(axis=0), projected.max(axis=0)
    # The spec's crop: the bounds with 5 % of the window on each side, at the view's aspect.
    size = 1.1 * max(hi - lo)
    window_lo = (lo + hi) / 2 - size / 2
    assert bpy.ops.shading_models.preview(models={"FLAT"}, resolution=100, samples="1", framing="FIT") == {"FINISHED"}
    tile = sheet_tile(addon_module, 0, 1, 100, 100)
    j, i = np.nonzero(tile[..., 3] > 0)
    shown_lo = np.array([i.min(), j.min()]) / 100
    shown_hi = np.array([i.max() + 1, j.max() + 1]) / 100
    np.testing.assert_allclose(shown_lo, (lo - window_lo) / size, atol=0.015)
    np.testing.assert_allclose(shown_hi, (hi - window_lo) / size, atol=0.015)
    assert max(shown_hi - shown_lo) > 0.88  # about 1/1.1 of the tile, where the camera's view gives it a tenth
    assert bpy.ops.shading_models.preview(models={"FLAT"}, resolution=100, samples="1") == {"FINISHED"}
    assert (sheet_tile(addon_module, 0, 1, 100, 100)[..., 3] > 0).sum() < len(i) / 20


# --- heat maps --------------------------------------------------------------------------------------------


def test_each_objects_heat_map_has_its_own_scale_and_the_report_lists_them(addon_module, capfd):
    """Suzanne's creases have far larger Laplacians than a coarse sphere's edges: on one shared
    scale the sphere's Mach bands are near black; scaled per object they reach the top colour."""
    bpy.ops.mesh.primitive_monkey_add(location=(-1.4, 0, 0))
    monkey = bpy.context.object
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, location=(1.4, 0, 0))
    ball = bpy.context.object
    scenes.point_light((-3.0, -4.0, 5.0))
    scenes.camera((0.0, -9.0, 0.0))
    render = bpy.context.scene.render
    render.resolution_x, render.resolution_y = 200, 100
    select_only(monkey, ball)
    capfd.readouterr()
    result = bpy.ops.shading_models.preview(models={"GOURAUD"}, extras={"MACH_BANDS"}, resolution=256, samples="1")
    assert result == {"FINISHED"}
    out = capfd.readouterr().out
    assert "Mach bands (Gouraud): scaled per object, 0 to each object's 99.5th percentile: '" in out
    gouraud, heat = (sheet_tile(addon_module, k, 2, 256, 128) for k in range(2))
    # |∇²I| of Gouraud's luminance over fully covered neighbourhoods, each half of the image one object.
    lum = gouraud[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    inner = np.zeros_like(lum, bool)
    around = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
    inner[1:-1, 1:-1] = np.all([gouraud[1 + dy : 127 + dy, 1 + dx : 255 + dx, 3] == 1 for dy, dx in around], axis=0)
    laplacian = np.zeros_like(lum)
    neighbours = lum[:-2, 1:-1] + lum[2:, 1:-1] + lum[1:-1, :-2] + lum[1:-1, 2:]
    laplacian[1:-1, 1:-1] = np.abs(neighbours - 4 * lum[1:-1, 1:-1])
    values, covered = laplacian * inner, gouraud[..., 3] > 0
    left, right = np.zeros_like(inner), np.zeros_like(inner)
    left[:, :128], right[:, 128:] = True, True
    monkey_top = np.percentile(values[covered & left], 99.5)  # over each object's covered pixels
    ball_top = np.percentile(values[covered & right], 99.5)
    shared_top = np.percentile(values[covered], 99.5)
    assert ball_top < 0.5 * shared_top  # on a shared scale the ball would stay in the dark half
    for name, top in (("Suzanne", monkey_top), ("Icosphere", ball_top)):
        reported = float(out.split(f"'{name}' ")[1].split(",")[0].split()[0])
        assert reported == pytest.approx(top, rel=0.05)
    # Per object: the ball's brightest pixels reach the heat map's top colour (light yellow).
    top_colour = (heat[..., 0] > 0.95) & (heat[..., 2] > 0.7)
    assert (top_colour & right).sum() >= 0.004 * (covered & right).sum()
