"""The screen-space sample source: Blender's projection, near-plane clipping,
perspective-correct weights, the depth test, antialiasing samples and framing.

Expectations are written out here: ray–plane intersections per pixel, and the view frame
from the camera's lens, sensor and shift as docs/theory.md states it. The comparison with
Blender's own functions is in tests/integration/test_camera.py.
"""

import numpy as np
import pytest

from addon.shading.screen import (
    Camera,
    clip_triangles,
    fit_window,
    nearest,
    rasterize,
    sample_offsets,
    view_frame,
    visible_bounds,
)


def camera_at(z=5.0, perspective=True, half=(0.5, 0.375), size=(64, 48), near=1e-3, shift=(0.0, 0.0)):
    """A camera at (0, 0, z) looking down −Z; ``half`` is the frame's half size."""
    world_to_camera = np.eye(4)
    world_to_camera[2, 3] = -z
    frame = (shift[0] - half[0], shift[0] + half[0], shift[1] - half[1], shift[1] + half[1])
    return Camera(world_to_camera, perspective, frame, *size, near=near)


def quad(z_of, half=1.0):
    """Two triangles of a square, each corner's z given by z_of(x, y)."""
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    p = np.array([(x, y, z_of(x, y)) for x, y in corners])
    return np.stack([p[[0, 1, 2]], p[[0, 2, 3]]])


def pixel_rays(camera, pixel):
    """(x, y) of the direction (x, y, −1) through each pixel centre (camera space = world space shifted)."""
    i, j = pixel % camera.width, pixel // camera.width
    left, right, bottom, top = camera.frame
    return left + (i + 0.5) / camera.width * (right - left), bottom + (j + 0.5) / camera.height * (top - bottom)


def all_pixels(camera):
    return np.arange(camera.width * camera.height)


def plane_hits(camera, z_plane, x_range, y_range, eye_z):
    """Pixels whose ray from (0, 0, eye_z) meets the plane z = z_plane inside the ranges, in front of the near plane."""
    pixel = all_pixels(camera)
    x, y = pixel_rays(camera, pixel)
    t = eye_z - z_plane  # the ray (x·t, y·t, eye_z − t) reaches the plane at t
    hit = (t >= camera.near) & (x_range[0] < x * t) & (x * t < x_range[1]) & (y_range[0] < y * t) & (y * t < y_range[1])
    return pixel[hit]


# --- Blender's view frame -----------------------------------------------------------------------


def frame_of(fit="AUTO", resolution=(1920, 1080), aspect=(1.0, 1.0), shift=(0.0, 0.0), perspective=True):
    return view_frame(
        perspective=perspective, lens=50.0, sensor=(36.0, 24.0), sensor_fit=fit, ortho_scale=7.0,
        shift=shift, resolution=resolution, pixel_aspect=aspect,
    )


@pytest.mark.parametrize(
    ("fit", "resolution", "aspect", "width", "height"),
    [
        # AUTO: the sensor width across the wider displayed side.
        ("AUTO", (1920, 1080), (1, 1), 36 / 50, 36 / 50 * 1080 / 1920),
        ("AUTO", (1080, 1920), (1, 1), 36 / 50 * 1080 / 1920, 36 / 50),
        ("AUTO", (1000, 800), (1, 2), 36 / 50 * 1000 / 1600, 36 / 50),  # displayed 1000 × 1600: portrait
        # HORIZONTAL: the sensor width across the width, portrait or not.
        ("HORIZONTAL", (1080, 1920), (1, 1), 36 / 50, 36 / 50 * 1920 / 1080),
        ("HORIZONTAL", (1920, 1080), (2, 1), 36 / 50, 36 / 50 * 1080 / 3840),
        # VERTICAL: the sensor height across the height.
        ("VERTICAL", (1920, 1080), (1, 1), 24 / 50 * 1920 / 1080, 24 / 50),
        ("VERTICAL", (1080, 1920), (1, 3), 24 / 50 * 1080 / 5760, 24 / 50),
    ],
)
def test_the_view_frame_fits_the_sensor_as_blender_does(fit, resolution, aspect, width, height):
    left, right, bottom, top = frame_of(fit, resolution, aspect)
    np.testing.assert_allclose([right - left, top - bottom], [width, height], rtol=1e-12)
    np.testing.assert_allclose([left + right, bottom + top], [0, 0], atol=1e-15)


def test_shift_moves_the_frame_by_shift_times_the_fitted_size_so_the_centre_moves_the_other_way():
    for fit, resolution in [("AUTO", (1920, 1080)), ("HORIZONTAL", (1080, 1920)), ("VERTICAL", (1920, 1080))]:
        left, right, bottom, top = frame_of(fit, resolution, shift=(0.2, -0.1))
        size = 36 / 50 if fit != "VERTICAL" else 24 / 50
        np.testing.assert_allclose([(left + right) / 2, (bottom + top) / 2], [0.2 * size, -0.1 * size], rtol=1e-12)
    camera = Camera(np.eye(4), True, frame_of(shift=(0.2, 0.0)), 64, 36)
    uv, _ = camera.project(np.array([[0.0, 0.0, -5.0]]))
    np.testing.assert_allclose(uv, [[0.3, 0.5]], atol=1e-12)  # a landscape AUTO frame: shift is in widths


def test_an_orthographic_frame_spans_ortho_scale():
    left, right, bottom, top = frame_of(resolution=(1080, 1920), perspective=False, shift=(0.1, 0.0))
    np.testing.assert_allclose([right - left, top - bottom, (left + right) / 2], [7 * 1080 / 1920, 7, 0.7], rtol=1e-12)


def test_the_window_matrix_maps_the_frame_to_clip_space_edges():
    for perspective in (True, False):
        camera = camera_at(perspective=perspective, shift=(0.1, -0.2), near=0.5)
        matrix = camera.window_matrix(far=40.0)
        left, right, bottom, top = camera.frame
        depth = 3.0
        scale = depth if perspective else 1.0
        corners = np.array([[left * scale, bottom * scale, -depth, 1], [right * scale, top * scale, -depth, 1]])
        clip = corners @ matrix.T
        np.testing.assert_allclose(clip[:, :2] / clip[:, 3:], [[-1, -1], [1, 1]], atol=1e-12)
        for z, ndc in [(-0.5, -1.0), (-40.0, 1.0)]:  # near and far planes
            c = matrix @ np.array([0, 0, z, 1.0])
            assert c[2] / c[3] == pytest.approx(ndc)


# --- samples --------------------------------------------------------------------------------------


def test_perspective_correct_weights_put_each_pixel_on_the_plane_its_ray_hits():
    camera = camera_at()
    triangles = quad(lambda x, y: 0.8 * x + 0.3 * y)  # a tilted plane z = 0.8x + 0.3y
    samples = rasterize(camera, triangles)
    assert len(samples.pixel) > 500
    points = np.einsum("sk,skd->sd", samples.bary, triangles[samples.triangle])
    x, y = pixel_rays(camera, samples.pixel)
    # Ray from (0, 0, 5) along (x, y, −1): t where 5 − t = 0.8·x·t + 0.3·y·t.
    t = 5.0 / (1.0 + 0.8 * x + 0.3 * y)
    np.testing.assert_allclose(points, np.stack([x * t, y * t, 5.0 - t], 1), atol=1e-9)
    np.testing.assert_allclose(samples.depth, t, rtol=1e-12)


def test_orthographic_rays_are_parallel():
    camera = camera_at(perspective=False, half=(1.5, 1.125))
    triangles = quad(lambda x, y: 0.5 * x)
    samples = rasterize(camera, triangles)
    points = np.einsum("sk,skd->sd", samples.bary, triangles[samples.triangle])
    x, y = pixel_rays(camera, samples.pixel)
    np.testing.assert_allclose(points[:, :2], np.stack([x, y], 1), atol=1e-12)
    np.testing.assert_allclose(points[:, 2], 0.5 * x, atol=1e-12)


def test_the_nearest_surface_wins_each_pixel_and_each_pixel_once():
    camera = camera_at()
    back = rasterize(camera, quad(lambda x, y: -1.0, half=1.0))
    front = rasterize(camera, quad(lambda x, y: 1.0, half=0.5))
    (keep_back, keep_front), covered = nearest([back, front])
    assert len(np.unique(covered)) == len(covered)
    assert set(front.pixel[keep_front]) == set(front.pixel)  # the front square is never hidden
    assert not set(back.pixel[keep_back]) & set(front.pixel)
    assert len(covered) == len(set(back.pixel) | set(front.pixel))


def test_triangles_behind_the_camera_are_skipped():
    camera = camera_at(z=0.0)
    samples = rasterize(camera, quad(lambda x, y: 1.0))  # at z = +1, behind a camera looking down −Z
    assert len(samples.pixel) == 0


# --- the near plane ---------------------------------------------------------------------------------


def standing_camera(near):
    """A camera at (0, 0, 1) looking along +Y (level), over the floor z = 0."""
    world_to_camera = np.array([[1.0, 0, 0, 0], [0, 0, 1, -1], [0, -1, 0, 0], [0, 0, 0, 1]])
    return Camera(world_to_camera, True, (-0.6, 0.6, -0.45, 0.45), 80, 60, near=near)


def floor_hits(camera, half):
    """Pixels whose ray from (0, 0, 1) meets the floor square |x|, |y| < half beyond the near plane, and where."""
    pixel = all_pixels(camera)
    x, y = pixel_rays(camera, pixel)  # camera space: direction (x, y, −1) = world (x, 1, y)
    with np.errstate(divide="ignore"):
        t = np.where(y < 0, -1.0 / y, np.inf)  # world z = 1 + y·t reaches 0
    world = np.stack([x * t, t, np.zeros_like(t)], axis=1)
    hit = (y < 0) & (t >= camera.near) & (np.abs(world[:, 0]) < half) & (world[:, 1] < half)
    return pixel[hit], world[hit], t[hit]


@pytest.mark.parametrize("near", [3.0, 0.1, 1e-3])  # 3: the near plane cuts the floor on screen
def test_a_floor_under_a_standing_camera_is_clipped_at_the_near_plane_not_dropped(near):
    camera = standing_camera(near)
    half = 1000.0  # every triangle of the floor crosses the near plane
    floor = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])
    triangles = floor[[[0, 1, 2], [0, 2, 3]]]
    samples = rasterize(camera, triangles)
    pixel, world, t = floor_hits(camera, half)
    assert len(pixel) > 1000
    order = np.argsort(samples.pixel)
    # Each pixel whose ray meets the floor is covered exactly once, across the shared diagonal too.
    np.testing.assert_array_equal(samples.pixel[order], pixel)
    points = np.einsum("sk,skd->sd", samples.bary[order], triangles[samples.triangle[order]])
    np.testing.assert_allclose(points, world, atol=1e-6 * half)
    np.testing.assert_allclose(samples.depth[order], t, rtol=1e-9)
    assert np.all(samples.bary >= -1e-9) and np.allclose(samples.bary.sum(axis=1), 1.0)


def test_clipping_keeps_weights_of_the_original_triangle():
    # One vertex behind the near plane: the visible part is a quad, two pieces.
    triangle = np.array([[[-1.0, -1.0, -2.0], [1.0, -1.0, -2.0], [0.0, 1.0, 1.0]]])
    planes = np.array([[0, 0, -1, -0.5]])  # depth >= 0.5
    clipped = clip_triangles(triangle, planes)
    assert clipped.whole == 0 and len(clipped.corners) == 2 and np.all(clipped.source == 0)
    rebuilt = np.einsum("skm,md->skd", clipped.weights, triangle[0])
    np.testing.assert_allclose(rebuilt, clipped.corners, atol=1e-12)
    assert np.all(clipped.corners[..., 2] <= -0.5 + 1e-12)
    np.testing.assert_allclose(clipped.weights.sum(axis=2), 1.0)


def test_a_triangle_wholly_outside_one_plane_is_dropped_and_one_inside_all_is_kept_as_it_is():
    inside = np.array([[0.0, 0, -2], [1, 0, -2], [0, 1, -2]])
    behind = inside * [1, 1, -1]
    clipped = clip_triangles(np.stack([behind, inside]), standing_camera(0.1).planes(1.0)[:1])
    assert clipped.whole == 1 and len(clipped.corners) == 1
    np.testing.assert_array_equal(clipped.corners[0], inside)
    assert clipped.source.tolist() == [1]


def test_a_shared_edge_crossing_the_near_plane_leaves_no_gap_and_no_overlap():
    # A fan of thin triangles around a vertex behind the camera: many edges cross the near plane.
    camera = standing_camera(0.05)
    angles = np.linspace(-0.3, 0.3, 40)
    centre = np.array([0.0, -0.5, 0.0])
    rim = np.stack([30 * np.sin(angles), 30 * np.cos(angles), np.zeros_like(angles)], axis=1)
    triangles = np.stack([np.broadcast_to(centre, rim[:-1].shape), rim[:-1], rim[1:]], axis=1)
    samples = rasterize(camera, triangles)
    assert len(np.unique(samples.pixel)) == len(samples.pixel) > 200
    pixel, world, _ = floor_hits(camera, 100.0)
    a, b, c = (triangles[:, k, None, :2] for k in range(3))  # is each floor point inside a triangle?
    p = world[None, :, :2]

    def side(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    s0, s1, s2 = side(a, b, p), side(b, c, p), side(c, a, p)
    inside = ((s0 > 0) & (s1 > 0) & (s2 > 0)) | ((s0 < 0) & (s1 < 0) & (s2 < 0))
    np.testing.assert_array_equal(np.sort(samples.pixel), pixel[inside.any(axis=0)])


# --- antialiasing and framing -----------------------------------------------------------------------


@pytest.mark.parametrize("count", [1, 4, 9, 16])
def test_sample_offsets_are_a_rotated_grid_with_a_column_and_a_row_each(count):
    offsets = sample_offsets(count)
    assert offsets.shape == (count, 2)
    np.testing.assert_allclose(offsets.mean(axis=0), 0.0, atol=1e-12)
    assert np.all(np.abs(offsets) < 0.5)
    for axis in (0, 1):  # N-rooks: one sample per column and per row of an N × N grid
        np.testing.assert_allclose(np.sort(offsets[:, axis]), (np.arange(count) + 0.5) / count - 0.5)
    if count == 4:  # the rotated-grid pattern of 4× MSAA
        assert {tuple(o) for o in np.abs(offsets * 8)} == {(3.0, 1.0), (1.0, 3.0)}


def test_sample_offsets_reject_a_count_that_is_no_square_grid():
    with pytest.raises(ValueError, match="one of"):
        sample_offsets(5)


def test_an_offset_camera_samples_its_pixels_moved_by_the_offset():
    camera = camera_at()
    moved = camera.offset(0.25, -0.375)
    points = np.array([[0.1, 0.2, 0.0], [-0.3, 0.05, 1.0]])
    uv, _ = camera.project(points)
    uv_moved, _ = moved.project(points)
    np.testing.assert_allclose(uv_moved * (64, 48) + (0.25, -0.375), uv * (64, 48), atol=1e-12)


def test_fit_frames_the_objects_bounds_inside_the_view_at_the_views_aspect():
    camera = camera_at()
    small = quad(lambda x, y: 0.0, half=0.2) + [0.5, 0.3, 0.0]  # off-centre, about an eighth of the view
    bounds = visible_bounds(camera, [small])
    uv, _ = camera.project(small.reshape(-1, 3))
    np.testing.assert_allclose(bounds, [*uv.min(axis=0), *uv.max(axis=0)], atol=1e-12)
    u0, v0, u1, v1 = fit_window(bounds, margin=0.05)
    assert u1 - u0 == pytest.approx(v1 - v0)  # the same fraction of both sides: pixels stay square
    assert u1 - u0 == pytest.approx(1.1 * max(bounds[2] - bounds[0], bounds[3] - bounds[1]))
    assert u0 <= bounds[0] and v0 <= bounds[1] and u1 >= bounds[2] and v1 >= bounds[3]
    framed = camera.window(u0, v0, u1, v1)
    uv_framed, _ = framed.project(small.reshape(-1, 3))
    np.testing.assert_allclose(uv_framed, (uv - (u0, v0)) / (u1 - u0), atol=1e-12)


def test_fit_stays_inside_the_view_and_bounds_stop_at_its_edges():
    camera = camera_at()
    wide = quad(lambda x, y: 0.0, half=50.0)  # far larger than the view
    assert visible_bounds(camera, [wide]) == (0.0, 0.0, 1.0, 1.0)
    assert fit_window((0.9, 0.4, 1.0, 0.5)) == pytest.approx((0.89, 0.395, 1.0, 0.505))  # pushed back inside
    assert fit_window((0.0, 0.0, 1.0, 1.0)) == (0.0, 0.0, 1.0, 1.0)
    assert visible_bounds(camera, [quad(lambda x, y: 9.0)]) is None  # behind the camera


def test_a_sliver_clipped_at_the_near_plane_stays_behind_it():
    """Hypothesis's find: a corner 6e-5 from the camera, clipped at near = 1e-3, leaves a
    sliver whose pixel centre lies a snap outside it; its weights once extrapolated 1/depth
    to 0.98855·near, in front of the near plane."""
    world_to_camera = np.array([
        [-6.7471270871142996e-01, 7.0020460197927570e-01, -2.3340153399309188e-01, 1.4004092039585514e-05],
        [7.0020460197927570e-01, 5.0724143784028741e-01, -5.0241381261342899e-01, 3.0144828756805744e-05],
        [-2.3340153399309188e-01, -5.0241381261342899e-01, -8.3252872912885656e-01, 4.9951723747731400e-05],
        [0.0, 0.0, 0.0, 1.0],
    ])
    camera = Camera(world_to_camera, perspective=True, width=6, height=19, near=1e-3,
                    frame=(-0.6666666666666666, 0.6666666666666666, -8.412968503004146, 8.850468503004146))
    samples = rasterize(camera, np.array([[[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [2.0, 0.0, 0.0]]]))
    assert len(samples.depth) and samples.depth.min() >= camera.near * (1 - 1e-9)
    assert np.allclose(samples.bary.sum(axis=1), 1.0)
