"""UDIM tiles: numbering, the tiles UV triangles reach, and that a triangle crossing tiles
is rasterised once over all tiles (shading/udim.py, shading/raster.py)."""

import numpy as np
import pytest

from addon.shading.raster import UVRaster
from addon.shading.udim import candidate_tiles, tile_number, tile_offset
from geometry import reaches_past_first_tile


@pytest.mark.parametrize(("u", "v", "number"), [(0, 0, 1001), (1, 0, 1002), (9, 0, 1010), (0, 1, 1011), (3, 7, 1074), (9, 99, 2000)])
def test_tile_numbers_and_offsets(u, v, number):
    assert tile_number(u, v) == number
    assert tile_offset(number) == (u, v)


@pytest.mark.parametrize("number", [1000, 2001, 0])
def test_no_tile_outside_1001_to_2000(number):
    with pytest.raises(ValueError, match="no UDIM tile"):
        tile_offset(number)


def tri(*corners):
    return np.array([corners], float)


def test_a_triangle_in_the_unit_square_reaches_tile_1001_only_even_touching_u_1():
    tiles, outside = candidate_tiles(tri((0, 0), (1, 0), (1, 1)))
    assert tiles.tolist() == [1001] and outside == 0
    assert not reaches_past_first_tile(tri((0, 0), (1, 0), (1, 1)))


def test_a_triangle_box_over_four_tiles_names_all_four():
    tiles, outside = candidate_tiles(tri((0.5, 0.5), (1.5, 0.5), (0.5, 1.5)))
    assert tiles.tolist() == [1001, 1002, 1011, 1012] and outside == 0


def test_triangles_past_the_grid_are_counted_and_their_inside_part_kept():
    uv = np.concatenate([
        tri((-0.5, 0.2), (0.5, 0.2), (0.5, 0.8)),  # left of u = 0: its right part is in 1001
        tri((-3, -3), (-2, -3), (-2, -2)),  # wholly outside: no tile
        tri((9.5, 0.1), (10.5, 0.1), (9.5, 0.9)),  # past u = 10: 1010 keeps its part
        tri((2.2, 3.1), (2.8, 3.1), (2.5, 3.9)),  # inside tile 1033
    ])
    tiles, outside = candidate_tiles(uv)
    assert tiles.tolist() == [1001, 1010, 1033]
    assert outside == 3
    assert reaches_past_first_tile(uv)


def test_no_triangles_no_tiles():
    tiles, outside = candidate_tiles(np.zeros((0, 3, 2)))
    assert tiles.tolist() == [] and outside == 0


def test_a_triangle_crossing_tiles_covers_each_texel_centre_once_over_all_tiles():
    """Rasterised per tile from the shifted UVs, the tiles together cover exactly the texel
    centres (i + ½)/W of the whole UV plane inside the triangle: none twice, none lost."""
    width = height = 16
    uv = tri((0.3, 0.2), (1.7, 0.45), (0.6, 1.8))
    tiles, _ = candidate_tiles(uv)
    covered = set()
    for number in tiles:
        u, v = tile_offset(number)
        raster = UVRaster(uv - (u, v), width, height)
        for chunk in raster.chunks():
            i, j = chunk.texel % width, chunk.texel // width
            points = {(u * width + a, v * height + b) for a, b in zip(i.tolist(), j.tolist(), strict=True)}
            assert not points & covered, "a texel centre baked into two tiles"
            covered |= points
    # The same centres by the edge functions over the whole 2×2-tile plane.
    x, y = np.meshgrid((np.arange(2 * width) + 0.5) / width, (np.arange(2 * height) + 0.5) / height)
    a, b, c = uv[0]

    def side(p, q):
        return (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0])

    inside = (side(a, b) > 0) & (side(b, c) > 0) & (side(c, a) > 0)
    expected = {(int(i), int(j)) for j, i in zip(*np.nonzero(inside), strict=True)}
    assert covered == expected
    assert tiles.tolist() == [1001, 1002, 1011, 1012]
