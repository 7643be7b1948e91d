"""Each model per texel against a direct evaluation (spec, "Shading models")."""

import numpy as np
import pytest

from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.margin import extend_margin
from addon.shading.materials import Material, Materials
from addon.shading.models import MODELS, Surface
from addon.shading.normals import vertex_normals
from addon.shading.raster import UVRaster
from addon.shading.vectors import normalize
from geometry import mesh_of
from margin_reference import hand_margin

# A bumpy quad strip: 3×2 quads, triangulated as (0, 1, 2), (0, 2, 3) per quad.
XS, YS = np.meshgrid(np.linspace(0, 3, 4), np.linspace(0, 2, 3))
POSITIONS = np.stack([XS.ravel(), YS.ravel(), 0.3 * np.sin(XS.ravel() * 2) * np.cos(YS.ravel() * 2)], 1)
QUADS = [(j * 4 + i, j * 4 + i + 1, (j + 1) * 4 + i + 1, (j + 1) * 4 + i) for j in range(2) for i in range(3)]
FACE_MATERIAL = [0, 1, 0, 1, 0, 1]
POINT = Light("POINT", position=(1.5, 1.0, 2.0))
SUN = Light("SUN", axis=(0.3, -0.2, 1.0), color=(0.3, 0.4, 0.5))
EYE = (1.0, -3.0, 4.0)
ATTENUATION = (1.0, 0.1, 0.05)
MATERIALS = [Material(), Material(diffuse_color=(0.2, 0.5, 0.9), specular_model="BLINN")]


def setup():
    mesh = mesh_of(POSITIONS, QUADS, face_material=FACE_MATERIAL)
    triangles = np.array([(4 * f, 4 * f + 1, 4 * f + 2) for f in range(6)] + [(4 * f, 4 * f + 2, 4 * f + 3) for f in range(6)])
    triangle_face = np.array(list(range(6)) * 2)
    lighting = Lighting(lights=(POINT, SUN), viewer=Viewer(position=EYE), attenuation=ATTENUATION)
    materials = Materials.from_list(MATERIALS)
    normals, _ = vertex_normals(mesh)
    surface = Surface(mesh, materials, lighting, vertex_normals=normals, triangles=triangles, triangle_face=triangle_face)
    corner_normals = normals[mesh.corner_verts]
    # UVs: the strip's own x, y scaled into the unit square.
    uv = POSITIONS[mesh.corner_verts, :2] / (3.0, 2.0)
    return surface, corner_normals, uv


def texels(uv, triangles, size=48):
    chunks = list(UVRaster(uv[triangles], size, size).chunks())
    return np.concatenate([c.triangle for c in chunks]), np.concatenate([c.bary for c in chunks])


def lit(surface, points, normals, rows):
    return illuminate(SurfaceSamples(points, normals), surface.materials.at(rows), surface.lighting)


def unit(v):
    return v / np.linalg.norm(v)


def flat_colour(quad, material):
    """FLAT's colour of one quad, written out: the equation at the mean of its vertices,
    with its Newell normal ½·Σ v_i × v_{i+1} (a cross product per edge), for the two lights
    above (no spot: S = 1) and the perspective viewer at EYE."""
    corners = POSITIONS[list(quad)]
    centroid = corners.mean(axis=0)
    n = unit(sum(np.cross(corners[k], corners[(k + 1) % 4]) for k in range(4)))
    v = unit(np.asarray(EYE) - centroid)
    od, os_ = np.array(material.diffuse_color), np.array(material.specular_color)
    colour = material.ka * od * np.ones(3)  # Ia = (1, 1, 1)
    for light in (POINT, SUN):
        if light.kind == "SUN":
            l, f_att = unit(np.asarray(light.axis)), 1.0
        else:
            to_light = np.asarray(light.position) - centroid
            d = np.linalg.norm(to_light)
            l = to_light / d
            c0, c1, c2 = ATTENUATION
            f_att = min(1.0, 1.0 / (c0 + c1 * d + c2 * d * d))
        n_l = n @ l
        if material.specular_model == "PHONG":
            r = 2.0 * n_l * n - l  # the mirror direction
            cosine = r @ v
        else:
            cosine = n @ unit(l + v)  # the half-way vector
        spec = max(cosine, 0.0) ** material.shininess if n_l > 0.0 else 0.0
        colour = colour + f_att * np.asarray(light.color) * (material.kd * od * max(n_l, 0.0) + material.ks * os_ * spec)
    return colour


def test_flat_texels_take_their_faces_colour():
    surface, _, uv = setup()
    tri, bary = texels(uv, surface.triangles)
    got = MODELS["FLAT"].shader(surface)(tri, bary)
    faces = np.array([flat_colour(quad, MATERIALS[m]) for quad, m in zip(QUADS, FACE_MATERIAL, strict=True)])
    face = surface.triangle_face[tri]
    assert set(face.tolist()) == set(range(6))  # every face has texels
    np.testing.assert_allclose(got, faces[face], rtol=1e-6, atol=1e-7)
    # One colour per face: every texel of a face is its first one, exactly.
    first = np.array([np.flatnonzero(face == f)[0] for f in range(6)])
    np.testing.assert_array_equal(got, got[first[face]])


def test_gouraud_texels_interpolate_the_corner_colours():
    surface, corner_normals, uv = setup()
    mesh, triangles = surface.mesh, surface.triangles
    tri, bary = texels(uv, triangles)
    got = MODELS["GOURAUD"].shader(surface)(tri, bary)
    corner_colors = lit(surface, mesh.positions[mesh.corner_verts], corner_normals, mesh.corner_material)
    expected = np.einsum("sk,skc->sc", bary, corner_colors[triangles[tri]].astype(np.float64))
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)
    # Inside its corners' range, channel by channel.
    lo, hi = corner_colors[triangles[tri]].min(axis=1), corner_colors[triangles[tri]].max(axis=1)
    assert np.all(got >= lo - 1e-6) and np.all(got <= hi + 1e-6)


def test_phong_texels_light_the_interpolated_renormalised_normal():
    surface, corner_normals, uv = setup()
    mesh, triangles = surface.mesh, surface.triangles
    tri, bary = texels(uv, triangles)
    got = MODELS["PHONG"].shader(surface)(tri, bary)
    corners = triangles[tri]
    points = np.einsum("sk,skd->sd", bary, mesh.positions[mesh.corner_verts[corners]])
    normals = normalize(np.einsum("sk,skd->sd", bary, corner_normals[corners]))
    expected = lit(surface, points, normals, mesh.face_material[surface.triangle_face[tri]])
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)


def test_phong_catches_a_highlight_that_gouraud_misses():
    # One big triangle whose corner normals lean outward; the mirror direction of the
    # light about the centre's normal points at the viewer: a highlight inside the face.
    positions = np.array([(-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (0.0, 1.0, 0.0)])
    corner_normals = normalize(np.array([(-0.5, -0.5, 1.0), (0.5, -0.5, 1.0), (0.0, 0.6, 1.0)]))
    mesh = mesh_of(positions, [(0, 1, 2)], corner_normals=corner_normals)
    lighting = Lighting(lights=(Light("SUN", axis=(0.0, 0.0, 1.0)),), viewer=Viewer(direction=(0.0, 0.0, 1.0)))
    materials = Materials.from_list([Material(ka=0.0, kd=0.2, ks=0.8, shininess=60)])
    uv = np.array([(0.0, 0.0), (1.0, 0.0), (0.5, 1.0)])
    tri, bary = texels(uv, np.array([[0, 1, 2]]), size=64)
    surface = Surface(mesh, materials, lighting, triangles=np.array([[0, 1, 2]]), triangle_face=np.array([0]))
    phong = MODELS["PHONG"].shader(surface)(tri, bary)[:, 0]
    gouraud = MODELS["GOURAUD"].shader(surface)(tri, bary)[:, 0]
    assert phong.max() > 0.9 and gouraud.max() < 0.5


@pytest.mark.parametrize("margin", [0, 1, 3])
def test_margin_extends_colours_ring_by_ring(margin):
    width = height = 9
    rgba = np.zeros((81, 4), np.float32)
    filled = np.zeros(81, bool)
    centre = 4 * 9 + 4
    rgba[centre] = (0.2, 0.4, 0.6, 1.0)
    filled[centre] = True
    grown = extend_margin(rgba, filled, width, height, margin)
    i, j = np.arange(81) % 9, np.arange(81) // 9
    ring = np.abs(i - 4) + np.abs(j - 4) <= margin  # a diamond, as Blender's (and Cycles') Extend margin
    np.testing.assert_array_equal(filled, ring)
    assert grown == ring.sum() - 1
    np.testing.assert_allclose(rgba[ring], np.tile([0.2, 0.4, 0.6, 1.0], (ring.sum(), 1)), rtol=1e-6)
    assert np.all(rgba[~ring] == 0)


def test_margin_averages_where_two_colours_meet_and_stops_at_the_border():
    rgba = np.zeros((3, 4), np.float32)
    filled = np.array([True, False, True])
    rgba[0], rgba[2] = (1, 0, 0, 1), (0, 0, 1, 1)
    extend_margin(rgba, filled, 3, 1, 5)
    np.testing.assert_allclose(rgba[1], [0.5, 0, 0.5, 1])


@pytest.mark.parametrize("width, height", [(1, 1), (1, 6), (6, 1), (2, 2), (3, 3), (9, 5), (40, 23)])
def test_the_margin_starts_from_the_filled_texels_with_an_unfilled_or_missing_8_neighbour(width, height):
    """The frontier the margin grows from, against its definition texel by texel: a filled
    texel with an unfilled 8-neighbour, or on the image's edge (random fillings, and full);
    and the first ring found from the empty texels: those with a filled 8-neighbour."""
    from addon.shading.margin import _boundary, _empty_next_to_filled

    rng = np.random.default_rng(width * 100 + height)
    for share in (0.3, 0.8, 0.97, 0.995, 1.0):  # the frontier over the image, then from the empty texels
        filled = rng.random(width * height) < share
        grid = filled.reshape(height, width)
        expected = [j * width + i for j in range(height) for i in range(width) if grid[j, i] and not all(
            0 <= j + dj < height and 0 <= i + di < width and grid[j + dj, i + di]
            for dj in (-1, 0, 1) for di in (-1, 0, 1))]
        assert _boundary(filled, width, height).tolist() == expected
        first_ring = [j * width + i for j in range(height) for i in range(width) if not grid[j, i] and any(
            0 <= j + dj < height and 0 <= i + di < width and grid[j + dj, i + di]
            for dj in (-1, 0, 1) for di in (-1, 0, 1))]
        assert _empty_next_to_filled(filled, width, height).tolist() == first_ring


@pytest.mark.parametrize("width, height", [(1, 7), (5, 5), (37, 21)])
def test_the_margin_grows_alike_from_the_empty_texels_and_from_the_frontier(monkeypatch, width, height):
    """Mostly covered images start their first ring from the empty texels, others from the
    filled region's frontier: the same colours, coverage and count either way."""
    import addon.shading.margin as margin_module

    rng = np.random.default_rng(width + height)
    for share in (0.2, 0.9, 0.99):
        filled = rng.random(width * height) < share
        rgba = np.where(filled[:, None], rng.random((width * height, 4)), 0.0).astype(np.float32)
        grown = []
        for sparse in (0.0, 1.0):  # the frontier always, then the empty texels always
            monkeypatch.setattr(margin_module, "SPARSE_SHARE", sparse)
            image, mask = rgba.copy(), filled.copy()
            grown.append((extend_margin(image, mask, width, height, 3), image, mask))
        (count, image, mask), (count2, image2, mask2) = grown
        assert count == count2 and np.array_equal(mask, mask2) and np.array_equal(image, image2)


@pytest.mark.parametrize("width, height", [(1, 9), (13, 1), (17, 11)])
@pytest.mark.parametrize("contiguous", [True, False])
def test_the_margin_is_its_definition_ring_by_ring(width, height, contiguous):
    """extend_margin against the margin written out with loops (``margin_reference``), on
    random fillings (mostly empty and mostly filled, so both first rings), on contiguous RGBA
    and on a strided view of it."""
    rng = np.random.default_rng(width * 31 + height)
    for share in (0.15, 0.7, 0.97):
        filled = rng.random(width * height) < share
        rgba = np.where(filled[:, None], rng.random((width * height, 4)), 0.0).astype(np.float32)
        expected = hand_margin(rgba.reshape(height, width, 4), 3).reshape(-1, 4)
        expected_filled = expected[:, 3] > 0
        image = rgba.copy() if contiguous else np.repeat(rgba, 2, axis=1)[:, ::2]
        mask = filled.copy()
        extend_margin(image, mask, width, height, 3)
        np.testing.assert_allclose(image, expected, rtol=1e-6, atol=1e-7)
        assert np.array_equal(mask, expected_filled)
        assert np.array_equal(image[:, 3] > 0, mask | (rgba[:, 3] > 0))


def test_fast_phong_shades_the_triangles_too_small_to_pay_for_its_set_up_by_exact_phong(monkeypatch):
    """Given the samples each triangle will hold (an image's UV areas in texels), FAST_PHONG
    sets its polynomials and their bound up only for triangles of FAST_PHONG_MIN_SAMPLES or
    more, and shades the others by exact Phong: the same colours as PHONG there, bit for bit,
    and fast Phong's own elsewhere, as without the hint; the report counts them apart."""
    from dataclasses import replace

    import addon.shading.models as models
    from addon.shading.models import FAST_PHONG_MIN_SAMPLES, describe_fallback

    monkeypatch.setattr(models, "FAST_PHONG_CHOICE_TRIANGLES", 12)  # the strip's 12 triangles are enough here

    surface, _, uv = setup()
    surface = replace(surface, fast_phong_tolerance=0.7)  # the strip is coarse: some fall back for their error, not all
    tri, bary = texels(uv, surface.triangles)
    count = len(surface.triangles)
    small = np.arange(count) % 3 == 0
    hint = np.where(small, FAST_PHONG_MIN_SAMPLES - 0.5, FAST_PHONG_MIN_SAMPLES)
    shader = MODELS["FAST_PHONG"].shader(replace(surface, samples_per_triangle=hint))
    plain = MODELS["FAST_PHONG"].shader(surface)
    phong = MODELS["PHONG"].shader(surface)
    got, fast, exact = shader(tri, bary), plain(tri, bary), phong(tri, bary)
    on_small = small[tri]
    assert on_small.any() and (~on_small).any()
    np.testing.assert_array_equal(got[on_small], exact[on_small])
    np.testing.assert_array_equal(got[~on_small], fast[~on_small])
    assert np.abs(fast[on_small] - exact[on_small]).max() > 0  # the Taylor method differs there (mostly)
    assert shader._fast_phong.count == count - small.sum()  # no polynomials for the small ones
    fell_back, triangles, shaded_small = shader.fallback
    assert (triangles, shaded_small) == (count, small.sum())
    assert fell_back == (plain.exact & ~small).sum() and 0 < fell_back < (~small).sum()
    assert plain.fallback == (plain.fell_back, count, 0)
    assert f"{small.sum()} (" in describe_fallback(*shader.fallback, 1 / 255)
    assert "fewer than" not in describe_fallback(*plain.fallback, 1 / 255)
    everything_small = MODELS["FAST_PHONG"].shader(replace(surface, samples_per_triangle=np.zeros(count)))
    np.testing.assert_array_equal(everything_small(tri, bary), exact)
    assert everything_small._fast_phong is None and everything_small.fallback == (0, count, count)
    # The method alone when asked (a tolerance of 1 or more), or on a surface of fewer triangles.
    alone = MODELS["FAST_PHONG"].shader(replace(surface, samples_per_triangle=np.zeros(count), fast_phong_tolerance=1.0))
    assert alone.small == 0 and not alone.exact.any()
    monkeypatch.setattr(models, "FAST_PHONG_CHOICE_TRIANGLES", 13)
    few = MODELS["FAST_PHONG"].shader(replace(surface, samples_per_triangle=np.zeros(count)))
    assert few.small == 0 and few._fast_phong.count == count
