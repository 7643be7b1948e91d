"""FAST_PHONG end to end: texels at triangle centroids, where Bishop & Weimer's method is exact,
and within its tolerance of PHONG everywhere, on coarse meshes and fine ones.

Per triangle, fast Phong holds ``L``, ``V`` (hence ``H``) and ``f_att`` at the centroid and
expands the normalised-normal dot products about it (spec, "Fast Phong"). At the centroid
itself the expansion has no error, so there fast Phong must equal the spec's equation
evaluated at the centroid with the interpolated, renormalised normal. The mesh is built
with UVs that put every triangle's centroid on a texel centre; a point light close to a
coarse, curved mesh, a soft-edged spot, a perspective camera and attenuation make holding
anything at the wrong place (a vertex) show.
"""

import math
import re

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from scenes import reference_color, select_only
from sheets import sheet_tile

# Every image these tests make must survive saving the .blend and opening it again.
pytestmark = pytest.mark.usefixtures("survives_reopen")

RESOLUTION = 128
CELL = 16  # texels per triangle cell in the UV layout
# The UV triangle in its cell, in texels: its centroid (5.5, 5.5) is the centre of texel (5, 5).
CORNERS = ((1.5, 1.5), (13.5, 1.5), (1.5, 13.5))
QUADS = 4  # quads per side: 32 triangles, 8 cells per row, 4 rows


def bumpy_patch():
    """A 4×4-quad patch over [−1, 1]², raised in the middle, two triangles per quad, each
    triangle with its own UV cell; alternate triangles use a PHONG and a BLINN material."""
    n = QUADS + 1
    verts = []
    for j in range(n):
        for i in range(n):
            x, y = -1 + 2 * i / QUADS, -1 + 2 * j / QUADS
            verts.append((x, y, 0.45 * (1 - x * x) * (1 - y * y) + 0.1 * x))
    faces = []
    for j in range(QUADS):
        for i in range(QUADS):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            faces += [(a, b, c), (a, c, d)] if (i + j) % 2 == 0 else [(a, b, d), (b, c, d)]
    mesh = bpy.data.meshes.new("Patch")
    mesh.from_pydata(verts, [], faces)
    uv = mesh.uv_layers.new(name="UVMap")
    per_row = RESOLUTION // CELL
    for poly in mesh.polygons:
        cx, cy = poly.index % per_row, poly.index // per_row
        for corner, loop in zip(CORNERS, poly.loop_indices, strict=True):
            uv.data[loop].uv = ((cx * CELL + corner[0]) / RESOLUTION, (cy * CELL + corner[1]) / RESOLUTION)
        poly.material_index = poly.index % 2
    mesh.shade_smooth()
    obj = bpy.data.objects.new("Patch", mesh)
    obj.location = (0.2, -0.1, 0.05)
    obj.rotation_euler = (0.15, -0.1, 0.4)
    obj.scale = (1.1, 0.9, 1.0)
    bpy.context.scene.collection.objects.link(obj)
    phong = scenes.material("Phong", ka=0.1, kd=0.6, ks=0.5, shininess=6, diffuse_color=(0.9, 0.6, 0.3))
    blinn = scenes.material("Blinn", ka=0.2, kd=0.5, ks=0.6, shininess=10, diffuse_color=(0.3, 0.7, 0.9),
                            specular_color=(1.0, 0.9, 0.8), specular_model="BLINN")
    mesh.materials.append(phong)
    mesh.materials.append(blinn)
    return obj


def centroid_texel(index):
    per_row = RESOLUTION // CELL
    return (index % per_row) * CELL + 5, (index // per_row) * CELL + 5


def test_fast_phong_equals_the_equation_at_every_triangle_centroid():
    patch = bumpy_patch()
    scenes.point_light((0.35, 0.1, 0.9), color=(1.0, 0.95, 0.9), intensity=1.6)
    spot = scenes.point_light((-0.9, -0.7, 1.1), name="Spot", kind="SPOT", color=(0.5, 0.6, 1.0), intensity=1.2)
    spot.data.spot_size = math.radians(70)
    spot.data.spot_blend = 0.9
    spot.rotation_euler = (Vector((0.1, 0.1, 0.2)) - spot.location).to_track_quat("-Z", "Y").to_euler()
    scenes.camera((0.6, -1.6, 1.4), look_at=(0.1, 0.1, 0.1))
    scene = bpy.context.scene
    scene.shading_models.attenuation = (1.0, 0.6, 0.9)
    scenes.update()
    select_only(patch)
    # The polynomials alone (no fallback to exact Phong), since they are what is tested here.
    assert bpy.ops.shading_models.bake(
        target="IMAGE", model="FAST_PHONG", resolution=RESOLUTION, margin=0, fast_phong_tolerance=1e6
    ) == {"FINISHED"}
    image = bpy.data.images[f"Fast Phong_{patch.name}"]
    pixels = np.empty(RESOLUTION * RESOLUTION * 4, np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(RESOLUTION, RESOLUTION, 4)

    normals, positions = scenes.face_average_normals(patch)
    mesh = patch.data
    got, expected = [], []
    for poly in mesh.polygons:
        corners = list(poly.vertices)
        centroid = sum((positions[v] for v in corners), Vector()) / 3
        normal = sum((normals[v] for v in corners), Vector()).normalized()
        i, j = centroid_texel(poly.index)
        assert pixels[j, i, 3] == 1.0, "the centroid's texel is covered"
        got.append(pixels[j, i, :3])
        expected.append(reference_color(scene, mesh.materials[poly.material_index], centroid, normal))
    got, expected = np.array(got), np.array(expected)
    # The scene is one where the place matters: the light is close (d from about 0.5 to
    # 1.6 over the patch) and f_att ranges from about 0.3 to 0.6; the highlight shows.
    light = Vector((0.35, 0.1, 0.9))
    distances = [(light - positions[v]).length for v in range(len(positions))]
    assert min(distances) < 0.7 and max(distances) > 1.4
    assert expected.max() > 0.6
    # The spot's soft edge crosses the patch: S (held at the centroid too) is neither 0 nor 1 there.
    axis = -(spot.rotation_euler.to_matrix() @ Vector((0, 0, 1)))
    factors = [scenes.spot_factor((p - spot.location).normalized().dot(axis), spot.data.spot_size, spot.data.spot_blend)
               for p in positions]
    assert sum(0.05 < f < 0.95 for f in factors) >= 5
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=2e-6)


# --- error-bounded: within the tolerance of PHONG at every texel and pixel ---------------------

TOLERANCE = 1.0 / 255.0
FELL_BACK = re.compile(r"Fast Phong: (\d+) of (\d+) triangles \(([\d.]+)%\) shaded by exact Phong")


def coarse_and_fine(kind):
    if kind == "cube":  # face-averaged normals 90° apart at every corner
        return scenes.cube(size=1.6)
    if kind == "icosphere":
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, radius=0.9)
        obj = bpy.context.object
        bpy.ops.object.shade_smooth()
        return obj
    segments, rings = {"sphere_12x6": (12, 6), "sphere_96x48": (96, 48)}[kind]
    return scenes.uv_sphere(segments=segments, rings=rings, radius=0.9)


def lit_closely(obj):
    """A close point light, a soft spot and a close perspective camera: L, V, f_att and S all
    vary over each triangle, as well as the normals."""
    obj.data.materials.append(scenes.material("Shiny", ka=0.1, kd=0.7, ks=0.6, shininess=24))
    scenes.point_light((1.2, -1.0, 1.3), intensity=1.5)
    spot = scenes.point_light((-1.6, -1.2, 1.0), name="Spot", kind="SPOT", color=(0.5, 0.6, 1.0))
    spot.data.spot_size = math.radians(50)
    spot.data.spot_blend = 0.5
    spot.rotation_euler = (-spot.location).to_track_quat("-Z", "Y").to_euler()
    scenes.camera((0.5, -2.6, 1.2))
    bpy.context.scene.shading_models.attenuation = (1.0, 0.2, 0.3)
    scenes.update()
    select_only(obj)


def bake_image(model, name, **options):
    assert bpy.ops.shading_models.bake(
        target="IMAGE", model=model, name=name, resolution=256, margin=0, **options
    ) == {"FINISHED"}
    return scenes.image_pixels(name).reshape(-1, 4)


@pytest.mark.parametrize("kind", ["cube", "icosphere", "sphere_12x6", "sphere_96x48"])
def test_fast_phong_is_within_its_tolerance_of_phong_at_every_texel(kind, capfd):
    obj = coarse_and_fine(kind)
    lit_closely(obj)
    phong = bake_image("PHONG", "Phong")
    capfd.readouterr()
    fast = bake_image("FAST_PHONG", "Fast")
    fell_back, triangles, share = FELL_BACK.search(capfd.readouterr().out).groups()
    alone = bake_image("FAST_PHONG", "Taylor alone", fast_phong_tolerance=1e6)
    covered = phong[:, 3] == 1.0
    assert covered.sum() > 5000
    np.testing.assert_array_equal(fast[:, 3], phong[:, 3])
    worst = np.abs(fast[covered, :3] - phong[covered, :3]).max()
    assert worst <= TOLERANCE + 1e-6, f"{kind}: {worst * 255:.2f}/255 from Phong"
    # What the fallback buys: the method alone, on the same mesh.
    alone_worst = np.abs(alone[covered, :3] - phong[covered, :3]).max()
    assert int(triangles) == len(obj.data.loop_triangles)
    if kind in ("cube", "icosphere", "sphere_12x6"):
        assert alone_worst > 4 * TOLERANCE, f"{kind}: the method alone is already within {alone_worst * 255:.2f}/255"
        assert int(fell_back) > 0
    else:  # fine: the polynomials shade most of it
        assert float(share) < 50.0
    print(f"{kind}: worst {worst * 255:.3f}/255 with fallback ({share} % of {triangles} triangles), "
          f"{alone_worst * 255:.1f}/255 without")


def test_fast_phong_is_within_its_tolerance_of_phong_in_the_preview(addon_module):
    obj = coarse_and_fine("icosphere")
    lit_closely(obj)
    render = bpy.context.scene.render
    render.resolution_x = render.resolution_y = 200
    assert bpy.ops.shading_models.preview(models={"PHONG", "FAST_PHONG"}, resolution=200, samples="1") == {"FINISHED"}
    phong, fast = (sheet_tile(addon_module, k, 2, 200, 200) for k in range(2))
    covered = phong[..., 3] > 0
    assert covered.sum() > 5000
    assert np.abs(fast[covered, :3] - phong[covered, :3]).max() <= TOLERANCE + 1e-6


def test_the_tolerance_holds_for_the_values_as_stored_when_scale_multiplies_them():
    # scale multiplies the values before they are stored: the tolerance is on what is stored.
    obj = coarse_and_fine("sphere_96x48")
    lit_closely(obj)
    phong = bake_image("PHONG", "Phong", scale=4.0)
    fast = bake_image("FAST_PHONG", "Fast", scale=4.0)
    covered = phong[:, 3] == 1.0
    worst = np.abs(fast[covered, :3] - phong[covered, :3]).max()
    assert worst <= TOLERANCE + 1e-6, f"{worst * 255:.2f}/255 from Phong at scale 4"
    assert phong[covered, :3].max() > 1.0, "the scale shows in the stored values"
