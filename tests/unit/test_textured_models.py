"""Each model with a textured Od (spec, "Illumination" and "Shading models").

FLAT reads Od at the face centroid's UV, GOURAUD at each corner's UV, PHONG and
FAST_PHONG at each sample's interpolated UV. The texture is Closest-sampled so that the
expected Od is the texel under the UV, looked up here by hand (⌊u·W⌋, ⌊v·H⌋); the
equation is illuminate(), tested on its own against the spec in test_illumination.py.
"""

from dataclasses import replace

import numpy as np

from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials
from addon.shading.models import MODELS, Surface
from addon.shading.normals import vertex_normals
from addon.shading.raster import UVRaster
from addon.shading.texture import SurfaceTextures, Texture
from addon.shading.vectors import normalize
from geometry import mesh_of

XS, YS = np.meshgrid(np.linspace(0, 3, 4), np.linspace(0, 2, 3))
POSITIONS = np.stack([XS.ravel(), YS.ravel(), 0.3 * np.sin(XS.ravel() * 2) * np.cos(YS.ravel() * 2)], 1)
QUADS = [(j * 4 + i, j * 4 + i + 1, (j + 1) * 4 + i + 1, (j + 1) * 4 + i) for j in range(2) for i in range(3)]
FACE_MATERIAL = [0, 1, 0, 1, 0, 1]  # row 0 textured, row 1 not
MATERIALS = [Material(ka=0.3, kd=0.6, ks=0.4, shininess=9), Material(diffuse_color=(0.2, 0.5, 0.9), specular_model="BLINN")]
TW, TH = 7, 5
PIXELS = np.random.default_rng(5).uniform(0, 1, (TH, TW, 4)).astype(np.float32)
SUN = Light("SUN", axis=(0.3, -0.2, 1.0), color=(0.9, 0.8, 0.7))
POINT = Light("POINT", position=(1.5, 1.0, 2.0))


def od_at(uv):
    """The Closest texel under each UV (REPEAT), by hand."""
    i = np.floor(uv[:, 0] * TW).astype(int) % TW
    j = np.floor(uv[:, 1] * TH).astype(int) % TH
    return PIXELS[j, i, :3].astype(np.float64)


def setup(lights=(POINT, SUN), viewer=Viewer(position=(1.0, -3.0, 4.0)), flat=False):
    positions = POSITIONS * (1, 1, 0) if flat else POSITIONS
    mesh = mesh_of(positions, QUADS, face_material=FACE_MATERIAL)
    triangles = np.array([(4 * f, 4 * f + 1, 4 * f + 2) for f in range(6)] + [(4 * f, 4 * f + 2, 4 * f + 3) for f in range(6)])
    lighting = Lighting(lights=lights, viewer=viewer, attenuation=(1.0, 0.1, 0.05))
    normals, _ = vertex_normals(mesh)
    # Bake UVs: the strip scaled into the unit square; texture UVs: a shear of them, off
    # the texel grid, so each face reads several texels.
    bake_uv = positions[mesh.corner_verts, :2] / (3.0, 2.0)
    texture_uv = bake_uv @ np.array([[1.3, 0.2], [-0.15, 0.9]]) + (0.013, 0.021)
    textures = SurfaceTextures((Texture(PIXELS, interpolation="Closest"), None), (0, 0), (texture_uv,))
    surface = Surface(
        mesh, Materials.from_list(MATERIALS), lighting, vertex_normals=normals, triangles=triangles,
        triangle_face=np.array(list(range(6)) * 2), textures=textures,
    )
    return surface, normals[mesh.corner_verts], bake_uv, texture_uv


def texels(surface, bake_uv):
    chunks = list(UVRaster(bake_uv[surface.triangles], 40, 40).chunks())
    return np.concatenate([c.triangle for c in chunks]), np.concatenate([c.bary for c in chunks])


def expected_od(surface, rows, uv):
    od = surface.materials.diffuse[rows].copy()
    textured = rows == 0
    od[textured] = od_at(uv[textured])
    return od


def lit(surface, points, normals, rows, od):
    return illuminate(SurfaceSamples(points, normals), surface.materials.at(rows, od), surface.lighting)


def test_flat_reads_od_at_the_face_centroids_uv():
    surface, _, bake_uv, texture_uv = setup()
    mesh = surface.mesh
    tri, bary = texels(surface, bake_uv)
    got = MODELS["FLAT"].shader(surface)(tri, bary)
    centroid_uv = texture_uv.reshape(6, 4, 2).mean(axis=1)  # the mean of each quad's corner UVs
    faces = lit(surface, mesh.face_centroids, surface.face_normals.normals, mesh.face_material,
                expected_od(surface, mesh.face_material, centroid_uv))
    np.testing.assert_allclose(got, faces[surface.triangle_face[tri]], rtol=1e-6, atol=1e-7)
    attribute = MODELS["FLAT"].at_vertices(surface)
    assert attribute.domain == "CORNER"
    np.testing.assert_allclose(attribute.colors, np.repeat(faces, 4, axis=0), rtol=1e-6, atol=1e-7)


def test_gouraud_lights_each_corner_with_its_own_od_and_interpolates():
    surface, corner_normals, bake_uv, texture_uv = setup()
    mesh, triangles = surface.mesh, surface.triangles
    tri, bary = texels(surface, bake_uv)
    got = MODELS["GOURAUD"].shader(surface)(tri, bary)
    od = expected_od(surface, mesh.corner_material, texture_uv)
    corner_colors = lit(surface, mesh.positions[mesh.corner_verts], corner_normals, mesh.corner_material, od)
    expected = np.einsum("sk,skc->sc", bary, corner_colors[triangles[tri]].astype(np.float64))
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)


def test_phong_reads_od_at_every_samples_interpolated_uv():
    surface, corner_normals, bake_uv, texture_uv = setup()
    mesh, triangles = surface.mesh, surface.triangles
    tri, bary = texels(surface, bake_uv)
    got = MODELS["PHONG"].shader(surface)(tri, bary)
    corners = triangles[tri]
    points = np.einsum("sk,skd->sd", bary, mesh.positions[mesh.corner_verts[corners]])
    normals = normalize(np.einsum("sk,skd->sd", bary, corner_normals[corners]))
    uv = np.einsum("sk,skd->sd", bary, texture_uv[corners])
    rows = mesh.face_material[surface.triangle_face[tri]]
    expected = lit(surface, points, normals, rows, expected_od(surface, rows, uv))
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)
    textured = rows == 0
    assert len(np.unique(np.round(got[textured], 6), axis=0)) > 20  # the texture shows, texel by texel


def test_fast_phong_multiplies_ambient_and_diffuse_by_each_samples_od():
    # Flat strip, a sun and an orthographic viewer: fast Phong's polynomials are exact
    # (one normal per triangle, L and V constant), so it must equal textured Phong.
    surface, _, bake_uv, _ = setup(lights=(SUN,), viewer=Viewer(direction=(0.2, -0.3, 1.0)), flat=True)
    tri, bary = texels(surface, bake_uv)
    fast = MODELS["FAST_PHONG"].shader(surface)(tri, bary)
    phong = MODELS["PHONG"].shader(surface)(tri, bary)
    np.testing.assert_allclose(fast, phong, rtol=1e-5, atol=1e-6)
    # And the same without textures is the untextured table Od again.
    plain = Surface(surface.mesh, surface.materials, surface.lighting, surface.vertex_normals, surface.triangles,
                    surface.triangle_face)
    untextured = MODELS["FAST_PHONG"].shader(plain)(tri, bary)
    rows = surface.triangle_material[tri]
    np.testing.assert_array_equal(fast[rows == 1], untextured[rows == 1])
    assert np.abs(fast[rows == 0] - untextured[rows == 0]).max() > 0.05


def test_fast_phong_with_one_textured_material_and_no_lights_is_ka_od_ia():
    surface, _, bake_uv, texture_uv = setup(lights=(), viewer=None)
    tri, bary = texels(surface, bake_uv)
    fast = MODELS["FAST_PHONG"].shader(surface)(tri, bary)
    uv = np.einsum("sk,skd->sd", bary, texture_uv[surface.triangles[tri]])
    rows = surface.triangle_material[tri]
    ka = surface.materials.ka[rows][:, None]
    np.testing.assert_allclose(fast, ka * expected_od(surface, rows, uv), rtol=1e-6, atol=1e-7)


def test_vertex_colours_go_to_the_corner_domain_when_a_vertexs_corners_read_different_od():
    surface, _, _, texture_uv = setup()
    attribute = MODELS["GOURAUD"].at_vertices(surface)
    assert attribute.domain == "CORNER"  # two materials meet at vertices already; see below for one
    one = Surface(
        mesh_of(POSITIONS, QUADS), Materials.from_list(MATERIALS[:1]), surface.lighting,
        surface.vertex_normals, textures=SurfaceTextures((Texture(PIXELS, interpolation="Closest"),), (0,), (texture_uv,)),
    )
    # Continuous UVs: every corner of a vertex has the vertex's UV, so one Od per vertex.
    point = MODELS["GOURAUD"].at_vertices(one)
    assert point.domain == "POINT"
    mesh = one.mesh
    vertex_uv = np.zeros((mesh.vertex_count, 2))
    vertex_uv[mesh.corner_verts] = texture_uv
    expected = illuminate(SurfaceSamples(mesh.positions, one.vertex_normals), one.materials.at(np.zeros(12, int), od_at(vertex_uv)),
                          one.lighting)
    np.testing.assert_allclose(point.colors, expected, rtol=1e-6, atol=1e-7)
    # A seam: the first quad's UVs moved by half the texture, so its corners read other texels.
    seam_uv = texture_uv.copy()
    seam_uv[:4] += (0.5, 0.5)
    seamed = Surface(mesh, one.materials, one.lighting, one.vertex_normals,
                     textures=SurfaceTextures(one.textures.textures, (0,), (seam_uv,)))
    corner = MODELS["GOURAUD"].at_vertices(seamed)
    assert corner.domain == "CORNER"
    expected = illuminate(SurfaceSamples(mesh.positions[mesh.corner_verts], one.vertex_normals[mesh.corner_verts]),
                          one.materials.at(np.zeros(24, int), od_at(seam_uv)), one.lighting)
    np.testing.assert_allclose(corner.colors, expected, rtol=1e-6, atol=1e-7)


def test_fast_phong_shades_a_call_without_textured_samples_as_a_mixed_call_does():
    # A chunk of samples all on untextured rows (no per-sample Od) on a textured surface: the
    # untextured weights, the same as those samples get inside a call that mixes both.
    surface, _, bake_uv, _ = setup()
    tri, bary = texels(surface, bake_uv)
    shader = MODELS["FAST_PHONG"].shader(replace(surface, fast_phong_tolerance=np.inf))
    plain = surface.triangle_material[tri] == 1
    assert plain.any() and not plain.all()
    np.testing.assert_array_equal(shader(tri[plain], bary[plain]), shader(tri, bary)[plain])
