"""FAST_PHONG end to end: texels at triangle centroids, where Bishop & Weimer's method is exact.

Per triangle, fast Phong holds ``L``, ``V`` (hence ``H``) and ``f_att`` at the centroid and
expands the normalised-normal dot products about it (spec, "Fast Phong"). At the centroid
itself the expansion has no error, so there fast Phong must equal the spec's equation
evaluated at the centroid with the interpolated, renormalised normal. The mesh is built
with UVs that put every triangle's centroid on a texel centre; a point light close to a
coarse, curved mesh, a soft-edged spot, a perspective camera and attenuation make holding
anything at the wrong place (a vertex) show.
"""

import math

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from scenes import reference_color, select_only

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
    assert bpy.ops.shading_models.bake(target="IMAGE", model="FAST_PHONG", resolution=RESOLUTION, margin=0) == {"FINISHED"}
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
