"""Ambient occlusion's directions and weights (addon/shading/hemisphere.py) and its share A
(addon/shading/visibility.Occlusion) against shares worked out by hand."""

import numpy as np
import pytest

from addon.shading import hemisphere, rays
from addon.shading.visibility import Occlusion


def test_the_directions_are_unit_in_opposite_pairs_and_spread_evenly():
    for samples in (1, 4, 16, 100):
        d = hemisphere.directions(samples)
        assert d.shape == (2 * samples, 3)
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
        np.testing.assert_array_equal(d[samples:], -d[:samples])
    d = hemisphere.directions(256)
    # Even over the sphere: every open hemisphere holds 256 of them (but one on its rim).
    rng = np.random.default_rng(3)
    for normal in rng.normal(size=(20, 3)):
        normal /= np.linalg.norm(normal)
        assert abs(np.count_nonzero(d @ normal > 0.0) - 256) <= 1
        # Σ max(N·d, 0) over an even set approximates the integral of cos over the hemisphere: M/4
        assert hemisphere.weights(normal[None], d).sum() == pytest.approx(512 / 4, rel=0.01)


def test_a_point_with_nothing_around_it_sees_all_of_its_hemisphere():
    cosines = hemisphere.weights(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), hemisphere.directions(8))
    a = hemisphere.unoccluded_share(cosines, np.zeros(cosines.shape, bool))
    np.testing.assert_array_equal(a, [1.0, 1.0])  # a zero normal too: no direction, nothing occluded


def wall(x=0.0, half=50.0):
    """A big wall in the plane x = ``x`` (two triangles)."""
    points = np.array([[x, -half, -half], [x, half, -half], [x, half, half], [x, -half, half]])
    return rays.Occluders(points, np.array([[0, 1, 2], [0, 2, 3]]))


@pytest.mark.parametrize("samples, tolerance", [(16, 0.07), (64, 0.02), (256, 0.006), (1024, 0.002)])
def test_a_wall_through_the_point_hides_half_of_its_cosine_weighted_hemisphere(samples, tolerance):
    # A point on the floor (N = +z) right at the foot of a wall x = 0: every direction with
    # d_x < 0 is blocked, which is half the cosine-weighted hemisphere exactly. A point on
    # the wall's other side and one farther than the distance see everything. The fixed
    # directions' error (measured: 0.063, 0.013, 0.0042, 0.0007) falls about as 1/samples.
    occlusion = Occlusion(wall(), samples, 10.0)
    points = np.array([[1e-6, 0.0, 0.0], [-1e-6, 0.0, 0.0], [20.0, 0.0, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    a = occlusion.share(points, normals, 1e-9)
    assert a[0] == pytest.approx(0.5, abs=tolerance) and a[1] == pytest.approx(0.5, abs=tolerance)
    assert a[2] == 1.0


def test_a_wall_at_a_distance_hides_the_analytic_share_and_nothing_beyond_the_ao_distance():
    # A point at height 0 facing +x toward a wall at distance h (infinite): the blocked share
    # of the cosine-weighted hemisphere about N = +x is the directions that reach the wall
    # within the distance D: with D = ∞, all of the hemisphere (A = 0); with D = 2h, those
    # within 60° of N: the cosine-weighted share sin²60° = 3/4, A = 1/4.
    occlusion = Occlusion(wall(x=1.0, half=1e4), 256, 2.0)
    a = occlusion.share(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), 1e-9)
    assert a[0] == pytest.approx(0.25, abs=0.01)
    assert Occlusion(wall(x=1.0, half=1e4), 64, 0.9).share(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), 1e-9)[0] == 1.0
