"""Texture sampling against values worked out by hand (spec, "Illumination": textured Od).

Texel (i, j) covers [i/W, (i+1)/W) × [j/H, (j+1)/H), its centre at ((i+½)/W, (j+½)/H);
the expectations below are texel values, their means and the B-spline weights, written
out, never the module's own helpers.
"""

import numpy as np
import pytest

from addon.shading.texture import EXTENSIONS, SurfaceTextures, Texture, missing_tiles, sample

MAGENTA = (1.0, 0.0, 1.0)  # what Cycles shows for a missing tile (test_cycles.py compares with Cycles itself)

W, H = 4, 3
# Texel (i, j) holds (i/10, j/10, (i + 10j)/100): every texel different, easy to read.
I, J = np.meshgrid(np.arange(W), np.arange(H))
PIXELS = np.stack([I / 10, J / 10, (I + 10 * J) / 100, np.ones_like(I, float)], -1).astype(np.float32)


def texel(i, j):
    return PIXELS[j % H, i % W, :3].astype(np.float64)


def centre(i, j):
    return ((i + 0.5) / W, (j + 0.5) / H)


def srgb_decode(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


@pytest.mark.parametrize("interpolation", ["Closest", "Linear"])
@pytest.mark.parametrize("extension", EXTENSIONS)
def test_texel_centres_return_the_texel(interpolation, extension):
    tex = Texture(PIXELS, interpolation=interpolation, extension=extension)
    uv = [centre(i, j) for j in range(H) for i in range(W)]
    expected = [texel(i, j) for j in range(H) for i in range(W)]
    np.testing.assert_allclose(sample(tex, uv), expected, atol=1e-7)


def test_closest_takes_the_texel_that_contains_the_uv():
    tex = Texture(PIXELS, interpolation="Closest")
    # Just inside texel (1, 2)'s lower-left corner, and just short of its upper-right one.
    uv = [(1 / W + 1e-9, 2 / H + 1e-9), (2 / W - 1e-9, 1 - 1e-9)]
    np.testing.assert_allclose(sample(tex, uv), [texel(1, 2), texel(1, 2)], atol=1e-7)


def test_linear_midpoints_are_means_of_their_texels():
    tex = Texture(PIXELS, interpolation="Linear", extension="EXTEND")
    between_columns = (2 / W, 0.5 / H)  # on the edge between texels (1, 0) and (2, 0)
    between_four = (2 / W, 2 / H)  # the corner shared by (1, 1), (2, 1), (1, 2), (2, 2)
    quarter = ((1.5 + 0.25) / W, (1.5 + 0.75) / H)  # from (1, 1)'s centre toward (2, 2)'s: ¼ in u, ¾ in v
    got = sample(tex, [between_columns, between_four, quarter])
    np.testing.assert_allclose(got[0], (texel(1, 0) + texel(2, 0)) / 2, atol=1e-7)
    np.testing.assert_allclose(got[1], (texel(1, 1) + texel(2, 1) + texel(1, 2) + texel(2, 2)) / 4, atol=1e-7)
    expected = 0.25 * (0.75 * texel(1, 1) + 0.25 * texel(2, 1)) + 0.75 * (0.75 * texel(1, 2) + 0.25 * texel(2, 2))
    np.testing.assert_allclose(got[2], expected, atol=1e-7)


def test_repeat_wraps_the_bilinear_neighbours_at_the_border():
    tex = Texture(PIXELS, interpolation="Linear", extension="REPEAT")
    # u = 0 lies between the last column and the first; v = 0 between the top row and the bottom.
    got = sample(tex, [(0.0, 0.5 / H), (0.5 / W, 0.0), (0.0, 0.0), (1.0, 0.5 / H), (-2.0, 0.5 / H)])
    np.testing.assert_allclose(got[0], (texel(W - 1, 0) + texel(0, 0)) / 2, atol=1e-7)
    np.testing.assert_allclose(got[1], (texel(0, H - 1) + texel(0, 0)) / 2, atol=1e-7)
    corners = (texel(W - 1, H - 1) + texel(0, H - 1) + texel(W - 1, 0) + texel(0, 0)) / 4
    np.testing.assert_allclose(got[2], corners, atol=1e-7)
    np.testing.assert_allclose(got[3:], [got[0], got[0]], atol=1e-7)  # whole periods later, the same


def test_extend_repeats_the_edge_texel_and_clip_reads_black_outside():
    outside = [(-0.3, 0.5 / H), (1.7, 2.5 / H), (0.5 / W, -5.0)]
    extend = sample(Texture(PIXELS, extension="EXTEND"), outside)
    np.testing.assert_allclose(extend, [texel(0, 0), texel(W - 1, 2), texel(0, 0)], atol=1e-7)
    clip = sample(Texture(PIXELS, extension="CLIP"), outside)
    np.testing.assert_array_equal(clip, np.zeros((3, 3)))
    # On the border, CLIP blends the edge texel with black: half of it at u = 0.
    border = sample(Texture(PIXELS, extension="CLIP"), [(0.0, 1.5 / H)])
    np.testing.assert_allclose(border[0], texel(0, 1) / 2, atol=1e-7)
    # EXTEND at the same place: the edge texel itself.
    np.testing.assert_allclose(sample(Texture(PIXELS, extension="EXTEND"), [(0.0, 1.5 / H)])[0], texel(0, 1), atol=1e-7)


def test_mirror_reflects_at_each_border():
    tex = Texture(PIXELS, interpolation="Closest", extension="MIRROR")
    # Columns left of 0 read 0, 1, 2, 3, then 3, 2, ... (…, 1, 0 | 0, 1, …).
    columns = [-1, -2, -4, -5, 4, 5, 7, 8]
    expected_columns = [0, 1, 3, 3, 3, 2, 0, 0]
    uv = [((i + 0.5) / W, 0.5 / H) for i in columns]
    np.testing.assert_allclose(sample(tex, uv), [texel(i, 0) for i in expected_columns], atol=1e-7)
    linear = Texture(PIXELS, interpolation="Linear", extension="MIRROR")
    np.testing.assert_allclose(sample(linear, [(0.0, 0.5 / H)])[0], texel(0, 0), atol=1e-7)  # mirrored neighbour: itself


def test_srgb_textures_are_interpolated_as_stored_then_decoded():
    stored = np.zeros((1, 2, 4), np.float32)
    stored[0, 1, :3] = 1.0
    tex = Texture(stored, srgb=True, interpolation="Linear", extension="EXTEND")
    got = sample(tex, [(0.5, 0.5), (0.25, 0.5), (0.75, 0.5), (0.375, 0.5)])
    # Halfway between stored 0 and 1: 0.5 encoded, decoded; the texel centres: 0 and 1.
    np.testing.assert_allclose(got[:, 0], srgb_decode([0.5, 0.0, 1.0, 0.25]), atol=1e-7)
    assert abs(got[0, 0] - 0.2140) < 1e-4  # not 0.5: decoding first would give the mean of 0 and 1


def test_cubic_is_the_uniform_b_spline_of_the_4x4_neighbours():
    tex = Texture(PIXELS, interpolation="Cubic", extension="REPEAT")
    smart = Texture(PIXELS, interpolation="Smart", extension="REPEAT")
    # At a texel centre the weights are 1/6, 4/6, 1/6 along each axis.
    w = {-1: 1 / 6, 0: 4 / 6, 1: 1 / 6}
    expected = sum(w[dx] * w[dy] * texel(1 + dx, 1 + dy) for dx in w for dy in w)
    np.testing.assert_allclose(sample(tex, [centre(1, 1)])[0], expected, atol=1e-7)
    # Halfway between centres along u: weights 1/48, 23/48, 23/48, 1/48.
    wu = {-1: 1 / 48, 0: 23 / 48, 1: 23 / 48, 2: 1 / 48}
    expected = sum(wu[dx] * w[dy] * texel(1 + dx, 1 + dy) for dx in wu for dy in w)
    np.testing.assert_allclose(sample(tex, [(2 / W, 1.5 / H)])[0], expected, atol=1e-7)
    np.testing.assert_array_equal(sample(smart, [(0.3, 0.7)]), sample(tex, [(0.3, 0.7)]))
    constant = Texture(np.full((3, 5, 4), 0.25, np.float32), interpolation="Cubic")
    np.testing.assert_allclose(sample(constant, np.random.default_rng(0).uniform(-2, 3, (50, 2))), 0.25, atol=1e-7)


def test_udim_reads_the_tile_of_the_uvs_integer_part_in_its_own_coordinates():
    tiles = {1001: PIXELS, 1002: PIXELS * 0 + 0.5, 1011: PIXELS[::-1].copy()}
    tex = Texture(tiles=tiles, interpolation="Closest", extension="REPEAT")
    uv = [
        centre(1, 2),  # tile 1001
        (1 + 0.3, 0.4),  # tile 1002 (constant 0.5)
        (0.5 / W, 1 + 0.5 / H),  # tile 1011, its bottom row: PIXELS' top row
        (2 + 0.5, 0.5),  # tile 1003: missing
        (-0.5 / W, 0.5 / H),  # u in (-1, 0): truncated to tile 1001, wrapped to its last column
        (10.5, 0.5),  # u >= 10: no tile
    ]
    got = sample(tex, uv)
    np.testing.assert_allclose(got[0], texel(1, 2), atol=1e-7)
    np.testing.assert_allclose(got[1], [0.5, 0.5, 0.5], atol=1e-7)
    np.testing.assert_allclose(got[2], texel(0, H - 1), atol=1e-7)
    np.testing.assert_array_equal(got[3], MAGENTA)
    np.testing.assert_allclose(got[4], texel(W - 1, 0), atol=1e-7)
    np.testing.assert_array_equal(got[5], MAGENTA)
    assert missing_tiles(tex, uv) == {1003: 1, 0: 1}


def hand_closest(pixels, u, v, extension):
    """The Closest texel of ``pixels`` at UV (u, v) in the tile's own coordinates, the extension
    written out: REPEAT wraps, EXTEND clamps, CLIP reads 0 outside, MIRROR reflects."""
    height, width = pixels.shape[:2]
    i, j = int(np.floor(u * width)), int(np.floor(v * height))

    def fold(k, size):
        if extension == "REPEAT":
            return k % size
        if extension == "MIRROR":
            k = -k - 1 if k < 0 else k
            k %= 2 * size
            return 2 * size - 1 - k if k >= size else k
        return min(max(k, 0), size - 1)

    if extension == "CLIP" and not (0 <= i < width and 0 <= j < height):
        return np.zeros(3)
    return pixels[fold(j, height), fold(i, width), :3].astype(np.float64)


@pytest.mark.parametrize("extension", ["EXTEND", "CLIP", "MIRROR", "REPEAT"])
def test_udim_tiles_past_1001_are_read_in_their_own_coordinates_under_every_extension(extension):
    # Under REPEAT any integer offset is invisible; EXTEND, CLIP and MIRROR show a tile read at
    # the wrong (u, v) offset (say (v, u)): tile 1013 is column 2, row 1, and 1003 column 2, row 0.
    gen = np.random.default_rng(9)
    tiles = {n: gen.uniform(0, 1, (H, W, 4)).astype(np.float32) for n in (1001, 1002, 1003, 1012, 1013)}
    tex = Texture(tiles=tiles, interpolation="Closest", extension=extension)
    for number, (column, row) in {1002: (1, 0), 1003: (2, 0), 1012: (1, 1), 1013: (2, 1)}.items():
        # Texel centres, and points just inside the tile's edges, where the extension decides.
        local = [((i + 0.5) / W, (j + 0.5) / H) for i in range(W) for j in range(H)] + [
            (0.001, 0.5), (0.999, 0.5), (0.5, 0.001), (0.5, 0.999), (0.001, 0.999)]
        uv = [(column + u, row + v) for u, v in local]
        got = sample(tex, uv)
        expected = [hand_closest(tiles[number], u, v, extension) for u, v in local]
        np.testing.assert_allclose(got, expected, atol=1e-7, err_msg=f"tile {number}, {extension}")
    # Linear at a tile's edge blends with the extension's neighbours: the tile's own, not another's.
    linear = Texture(tiles=tiles, interpolation="Linear", extension=extension)
    u, v = 2 + 0.2 / W, 1 + 0.3 / H  # tile 1013, near its lower-left corner
    x, y = 0.2 - 0.5, 0.3 - 0.5  # the texel coordinates minus the half texel
    weights = {(-1, -1): (-x) * (-y), (0, -1): (1 + x) * (-y), (-1, 0): (-x) * (1 + y),
               (0, 0): (1 + x) * (1 + y)}
    expected = sum(w * hand_closest(tiles[1013], (i + 0.5) / W, (j + 0.5) / H, extension)
                   for (i, j), w in weights.items())
    np.testing.assert_allclose(sample(linear, [(u, v)])[0], expected, atol=1e-7, err_msg=extension)


def test_huge_and_nan_uvs_do_not_break_the_lookup():
    for extension in EXTENSIONS:
        got = sample(Texture(PIXELS, extension=extension), [(1e300, -1e300), (np.inf, 0.5), (np.nan, 0.5)])
        assert got.shape == (3, 3) and np.all(np.isfinite(got))


def test_a_texture_needs_pixels_or_tiles_and_known_modes():
    with pytest.raises(ValueError):
        Texture()
    with pytest.raises(ValueError):
        Texture(PIXELS, interpolation="Nearest")
    with pytest.raises(ValueError):
        Texture(PIXELS, extension="WRAP")
    with pytest.raises(ValueError):
        Texture(np.zeros((0, 4, 4), np.float32))


def test_surface_textures_give_textured_rows_their_texture_and_others_the_table():
    tex = Texture(PIXELS, interpolation="Closest")
    corner_uvs = np.array([centre(0, 0), centre(3, 2), centre(1, 1)])
    textures = SurfaceTextures((None, tex), (0, 0), (corner_uvs,))
    table = np.array([(0.1, 0.2, 0.3), (9.0, 9.0, 9.0)])
    got = textures.diffuse(np.array([0, 1, 1]), table, lambda uv, picked: uv[picked])
    np.testing.assert_allclose(got, [table[0], texel(3, 2), texel(1, 1)], atol=1e-7)
    assert textures.diffuse(np.array([0, 0]), table, lambda uv, picked: uv[picked]) is None
    with pytest.raises(ValueError):
        SurfaceTextures((tex,), (1,), (corner_uvs,))
