"""The ray caster (addon/shading/rays.py) against shadows worked out by hand and against a
brute-force reference (every ray against every triangle, Möller–Trumbore, written here),
and the offset ε: no acne on a closed convex mesh, no light through a wall thicker than ε."""

import numpy as np
import pytest

from addon.shading import rays


def square(z=1.0, half=0.5, center=(0.0, 0.0)):
    """Two triangles: the square |x − cx|, |y − cy| ≤ half at height z."""
    cx, cy = center
    points = np.array([[cx - half, cy - half, z], [cx + half, cy - half, z], [cx + half, cy + half, z],
                       [cx - half, cy + half, z]])
    return points, np.array([[0, 1, 2], [0, 2, 3]])


def floor_points(count=61, half=1.5):
    """Sample points on z = 0, avoiding the exact edges of the shadows below (half-integers / 4)."""
    axis = np.linspace(-half, half, count) + 1e-3
    x, y = np.meshgrid(axis, axis)
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)


def brute_force(origins, ends_or_direction, points, corners, t_min, t_max=np.inf, toward_point=False):
    """Möller–Trumbore of every ray against every triangle: True where a ray meets one with
    t in (t_min, t_max) (t in length units along the unit direction)."""
    a, b, c = (points[corners[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    if toward_point:
        d = ends_or_direction[None, :] - origins
        length = np.linalg.norm(d, axis=1)
        d = d / length[:, None]
        t_max = length - t_min
    else:
        d = np.tile(ends_or_direction / np.linalg.norm(ends_or_direction), (len(origins), 1))
        t_max = np.full(len(origins), t_max)
    out = np.zeros(len(origins), bool)
    for start in range(0, len(origins), 256):
        part = slice(start, start + 256)
        o, dd = origins[part, None, :], d[part, None, :]
        p = np.cross(dd, e2[None])
        det = np.einsum("ntk,ntk->nt", np.broadcast_to(e1[None], p.shape), p)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - a[None]
            u = np.einsum("ntk,ntk->nt", s, p) * inv
            q = np.cross(s, np.broadcast_to(e1[None], s.shape))
            v = np.einsum("ntk,ntk->nt", np.broadcast_to(dd, q.shape), q) * inv
            t = np.einsum("ntk,ntk->nt", np.broadcast_to(e2[None], q.shape), q) * inv
        hit = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min) & (t < t_max[part, None])
        out[part] = hit.any(axis=1)
    return out


def test_a_square_above_the_floor_shadows_its_own_shape_under_a_sun_from_overhead():
    points, corners = square()
    occluders = rays.Occluders(points, corners)
    floor = floor_points()
    blocked = rays.Parallel(occluders, np.array([0.0, 0.0, 1.0])).blocked(floor, 1e-9)
    expected = (np.abs(floor[:, 0]) < 0.5) & (np.abs(floor[:, 1]) < 0.5)
    np.testing.assert_array_equal(blocked, expected)


def test_a_slanted_sun_shifts_the_shadow_by_the_height_times_the_slope():
    points, corners = square()
    direction = np.array([0.3, -0.2, 1.0])  # toward the light: the shadow moves the other way
    blocked = rays.Parallel(rays.Occluders(points, corners), direction).blocked(floor_points(), 1e-9)
    floor = floor_points()
    x, y = floor[:, 0] + 0.3, floor[:, 1] - 0.2  # where the ray is at z = 1
    np.testing.assert_array_equal(blocked, (np.abs(x) < 0.5) & (np.abs(y) < 0.5))


def test_a_point_light_throws_the_square_twice_as_large_from_twice_its_height():
    points, corners = square(z=1.0)
    blocked = rays.Converging(rays.Occluders(points, corners), np.array([0.0, 0.0, 2.0])).blocked(floor_points(), 1e-9)
    floor = floor_points()
    np.testing.assert_array_equal(blocked, (np.abs(floor[:, 0]) < 1.0) & (np.abs(floor[:, 1]) < 1.0))


def test_a_point_light_sees_nothing_beyond_itself_and_nothing_behind_the_sample():
    points, corners = square(z=1.0)
    occluders = rays.Occluders(points, corners)
    floor = floor_points()
    # The light below the square: the square is past the light, no shadow on the floor.
    assert not rays.Converging(occluders, np.array([0.0, 0.0, 0.5])).blocked(floor, 1e-9).any()
    # Samples above the square, the light above them: the square is behind the samples.
    above = floor + [0.0, 0.0, 2.0]
    assert not rays.Converging(occluders, np.array([0.0, 0.0, 3.0])).blocked(above, 1e-9).any()
    assert not rays.Parallel(occluders, np.array([0.0, 0.0, 1.0])).blocked(above, 1e-9).any()


def test_a_window_ends_parallel_rays_at_its_distance():
    points, corners = square(z=1.0)
    occluders = rays.Occluders(points, corners)
    floor = floor_points()
    under = (np.abs(floor[:, 0]) < 0.5) & (np.abs(floor[:, 1]) < 0.5)
    np.testing.assert_array_equal(rays.Parallel(occluders, np.array([0.0, 0.0, 1.0]), 1.5).blocked(floor, 1e-9), under)
    assert not rays.Parallel(occluders, np.array([0.0, 0.0, 1.0]), 0.9).blocked(floor, 1e-9).any()


def random_scene(seed, count=300):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-2.0, 2.0, (count, 3))
    points = (centers[:, None, :] + rng.normal(0.0, 0.3, (count, 3, 3))).reshape(-1, 3)
    corners = np.arange(3 * count).reshape(count, 3)
    origins = rng.uniform(-2.5, 2.5, (2000, 3))
    return points, corners, origins


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_parallel_rays_meet_what_every_ray_against_every_triangle_meets(seed):
    points, corners, origins = random_scene(seed)
    direction = np.random.default_rng(seed + 10).normal(size=3)
    for t_max in (np.inf, 0.7):
        got = rays.Parallel(rays.Occluders(points, corners), direction, t_max).blocked(origins, 1e-9)
        expected = brute_force(origins, direction, points, corners, 1e-9, t_max)
        assert 0.05 < expected.mean() < 0.95, "a scene with shadows and light"
        np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_converging_rays_meet_what_every_ray_against_every_triangle_meets(seed):
    # The light among the triangles: many cross the cube's faces about it, some its planes.
    points, corners, origins = random_scene(seed)
    light = np.random.default_rng(seed + 20).uniform(-1.0, 1.0, 3)
    got = rays.Converging(rays.Occluders(points, corners), light).blocked(origins, 1e-9)
    expected = brute_force(origins, light, points, corners, 1e-9, toward_point=True)
    assert 0.05 < expected.mean() < 0.95
    np.testing.assert_array_equal(got, expected)


def test_a_ray_through_the_edge_two_triangles_share_is_blocked():
    points, corners = square()  # the diagonal (−½, −½)–(½, ½) is shared
    on_diagonal = np.stack([np.linspace(-0.4, 0.4, 9)] * 2 + [np.zeros(9)], axis=1)
    occluders = rays.Occluders(points, corners)
    assert rays.Parallel(occluders, np.array([0.0, 0.0, 1.0])).blocked(on_diagonal, 1e-9).all()
    assert rays.Converging(occluders, np.array([0.0, 0.0, 3.0])).blocked(on_diagonal, 1e-9).all()


def icosphere(subdivisions=3):
    t = (1.0 + 5 ** 0.5) / 2.0
    points = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
              (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
             (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
             (8, 6, 7), (9, 8, 1)]
    points = [np.array(p, float) / np.linalg.norm(p) for p in points]
    for _ in range(subdivisions):
        cache, new = {}, []

        def middle(i, j, cache=cache):
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = points[i] + points[j]
                points.append(m / np.linalg.norm(m))
                cache[key] = len(points) - 1
            return cache[key]

        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(points), np.array(faces)


def test_no_acne_a_convex_mesh_lit_from_outside_never_shadows_what_faces_the_light():
    # A closed convex mesh: a point on it whose face looks at the light sees it. Samples at
    # the vertices (on six triangles each) and inside the faces (on one), at scale 1 and 1000.
    points, corners = icosphere(3)
    rng = np.random.default_rng(5)
    bary = rng.dirichlet((1.0, 1.0, 1.0), len(corners))
    inner = np.einsum("tk,tkd->td", bary, points[corners])
    normals = np.cross(points[corners[:, 1]] - points[corners[:, 0]], points[corners[:, 2]] - points[corners[:, 0]])
    for scale, shift in ((1.0, 0.0), (1000.0, 5000.0)):
        occluders = rays.Occluders(points * scale + shift, corners)
        for direction in (np.array([0.3, -0.5, 0.8]), np.array([0.0, 0.0, 1.0])):
            samples = np.concatenate([points, inner]) * scale + shift
            epsilon = rays.offset(occluders, samples)
            facing = np.concatenate([points @ direction > 1e-6, normals @ direction > 1e-6])
            blocked = rays.Parallel(occluders, direction).blocked(samples[facing], epsilon)
            assert not blocked.any(), f"{blocked.sum()} samples shadowed by their own surface at scale {scale}"
            light = 3.0 * direction * scale + shift
            toward = light - samples
            facing_point = np.concatenate([np.einsum("ij,ij->i", points, toward[:len(points)]),
                                           np.einsum("ij,ij->i", normals, toward[len(points):])]) > 1e-6
            assert not rays.Converging(occluders, light).blocked(samples[facing_point], epsilon).any()


def test_a_wall_thicker_than_the_offset_lets_no_light_through():
    # A closed slab of thickness w between z = 0 and z = w; samples on its lower face, the
    # light above. Every sample is shadowed by the upper face whenever w > ε.
    for thickness in (1e-3, 1e-5, 2.0 * rays.OFFSET * 10.0):
        top, corners = square(z=thickness, half=2.0)
        points = np.concatenate([top, top - [0.0, 0.0, thickness]])
        corners = np.concatenate([corners, corners + 4])
        occluders = rays.Occluders(points, corners)
        samples = floor_points(31, 1.5)  # on the lower face
        epsilon = rays.offset(occluders, samples)
        assert thickness > epsilon
        assert rays.Parallel(occluders, np.array([0.1, 0.2, 1.0])).blocked(samples, epsilon).all(), thickness
        assert rays.Converging(occluders, np.array([0.0, 0.0, 5.0])).blocked(samples, epsilon).all(), thickness


def test_the_offset_is_relative_to_the_scene_size():
    points, corners = square()
    occluders = rays.Occluders(points * 100.0, corners)
    assert rays.offset(occluders, np.zeros((1, 3))) == pytest.approx(rays.OFFSET * 100.0)
    assert rays.offset(occluders, np.full((1, 3), 1e4)) == pytest.approx(rays.OFFSET * 1e4)


def test_no_samples_and_no_occluders_block_nothing():
    points, corners = square()
    occluders = rays.Occluders(points, corners)
    none = rays.Occluders(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert rays.Parallel(occluders, np.array([0.0, 0.0, 1.0])).blocked(np.zeros((0, 3)), 1e-9).shape == (0,)
    assert not rays.Parallel(none, np.array([0.0, 0.0, 1.0])).blocked(floor_points(5), 1e-9).any()
    assert not rays.Converging(none, np.array([0.0, 0.0, 1.0])).blocked(floor_points(5), 1e-9).any()


def test_one_family_casts_a_direction_and_its_opposite():
    points, corners, origins = random_scene(4)
    occluders = rays.Occluders(points, corners)
    direction = np.array([0.2, -0.5, 0.7])
    backward = np.random.default_rng(7).random(len(origins)) < 0.5
    got = rays.Parallel(occluders, direction, 0.8).blocked(origins, 1e-9, backward)
    forward_only = rays.Parallel(occluders, direction, 0.8).blocked(origins, 1e-9)
    opposite = rays.Parallel(occluders, -direction, 0.8).blocked(origins, 1e-9)
    np.testing.assert_array_equal(got, np.where(backward, opposite, forward_only))
    assert got[backward].any() and got[~backward].any()
