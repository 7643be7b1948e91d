"""Property-based tests of the numpy core (hypothesis): invariants that hold for any mesh,
material, light and camera (spec: "Illumination", "Shading models", "Targets").

Example counts come from the profile in strategies.py (``HYPOTHESIS_PROFILE``, default
``ci``; ``make fuzz`` runs ``nightly``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from addon.shading.illumination import Lighting, SurfaceSamples, illuminate
from addon.shading.materials import Materials
from addon.shading.mesh import MeshArrays
from addon.shading.models import MODEL_IDS, MODELS, Surface
from addon.shading.normals import CANCELLED, corner_angles, face_normals, vertex_normals
from addon.shading.raster import SUBPIXEL, UVRaster
from addon.shading.screen import Camera, nearest, rasterize
from addon.shading.specular import specular_index
from addon.shading.taylor import evaluate
from geometry import mesh_of, taylor_coefficients
from strategies import (
    CORNERS,
    Scene,
    barycentrics,
    image_sizes,
    rotations,
    scenes,
    square_tilings,
    uv_triangles,
    vec3,
)

# --- helpers ------------------------------------------------------------------------------

# Outputs are float32: below its smallest normal number, rounding is absolute, not relative.
TINY = float(np.finfo(np.float32).tiny)


def raster_barycentrics(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """The barycentric weights of every texel one UV triangle covers, (S, 3)."""
    chunks = list(UVRaster(uv[None], width, height).chunks())
    return np.concatenate([c.bary for c in chunks]) if chunks else np.zeros((0, 3))


def samples_of(triangle_count: int, uv_image, extra: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Samples in every triangle: its corners, its centroid, ``extra`` weights, and the
    texels of one UV triangle on a small image (the same raster weights in each)."""
    weights = np.concatenate([CORNERS, np.full((1, 3), 1.0 / 3.0), np.array(extra).reshape(-1, 3), raster_barycentrics(*uv_image)])
    triangle = np.repeat(np.arange(triangle_count), len(weights))
    return triangle, np.tile(weights, (triangle_count, 1))


def interpolate(values: np.ndarray, triangles: np.ndarray, triangle: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Σ_k b_k·values[corner k] for (L, 3) per-corner values."""
    return np.einsum("sk,skd->sd", bary, values[triangles[triangle]])


def f_att(distance: np.ndarray, c) -> np.ndarray:
    """The spec's ``min(1, 1/(c0 + c1·d + c2·d²))`` (1 where the denominator is 0)."""
    with np.errstate(divide="ignore", over="ignore"):
        return np.minimum(1.0, 1.0 / (c[0] + c[1] * distance + c[2] * distance**2))


def upper_bound(m: Materials, lighting: Lighting, points: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``ka·Od·Ia + Σ f_att(d)·Il·(kd·Od + ks·Os)`` at each point, channel-wise (N, 3)."""
    od, os_ = m.diffuse[rows], m.specular[rows]
    bound = m.ka[rows, None] * od * np.asarray(lighting.ambient)
    for light in lighting.lights:
        if light.kind == "SUN":
            f = np.ones(len(points))
        else:
            f = f_att(np.linalg.norm(np.asarray(light.position) - points, axis=1), lighting.attenuation)
        bound = bound + f[:, None] * np.asarray(light.color) * (m.kd[rows, None] * od + m.ks[rows, None] * os_)
    return bound


class Baked:
    """One scene's shaders and the samples they shade."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.mesh = scene.mesh()
        self.corner_normals = scene.corner_normals(self.mesh)
        self.triangles, self.triangle_face = scene.triangles()
        self.materials = scene.materials
        self.lighting = scene.lighting
        self.surface = Surface(
            self.mesh,
            self.materials,
            self.lighting,
            vertex_normals=scene.vertex_normals(self.mesh),
            triangles=self.triangles,
            triangle_face=self.triangle_face,
            # FAST_PHONG as Bishop & Weimer's polynomials alone, which the fragile-sample
            # analysis below models: a triangle whose error bound is within rounding of the
            # tolerance may fall back on one side of a motion and not the other (a step of at
            # most the tolerance), and triangles that fall back are PHONG, tested as such.
            fast_phong_tolerance=np.inf,
        )
        self.material = self.mesh.face_material[self.triangle_face]
        self.corner_points = self.mesh.positions[self.mesh.corner_verts]

    def shade(self, model: str, triangle: np.ndarray, bary: np.ndarray) -> np.ndarray:
        return MODELS[model].shader(self.surface)(triangle, bary)

    def bound(self, model: str, triangle: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Each sample's upper bound, with ``f_att`` where the model evaluates it (its
        registry entry says where; a place this test does not know fails it)."""
        rows = self.material[triangle]
        evaluated_at = MODELS[model].evaluated_at
        if evaluated_at == "FACE_CENTROID":
            return upper_bound(self.materials, self.lighting, self.mesh.face_centroids[self.triangle_face[triangle]], rows)
        if evaluated_at == "VERTEX":  # a convex combination of the corners' values
            corners = [
                upper_bound(self.materials, self.lighting, self.corner_points[self.triangles[triangle, k]], rows)
                for k in range(3)
            ]
            return np.maximum(np.maximum(corners[0], corners[1]), corners[2])
        if evaluated_at == "SAMPLE":
            points = interpolate(self.corner_points, self.triangles, triangle, bary)
            return upper_bound(self.materials, self.lighting, points, rows)
        if evaluated_at == "HELD_AT_CENTROID":
            centroids = self.corner_points[self.triangles].mean(axis=1)
            return upper_bound(self.materials, self.lighting, centroids[triangle], rows)
        raise AssertionError(f"{model} is evaluated at {evaluated_at!r}, which this test does not know")

    def corner_colors(self) -> np.ndarray:
        """The illumination at every face corner, with its normal and its face's material."""
        samples = SurfaceSamples(self.corner_points, self.corner_normals)
        return illuminate(samples, self.materials.at(self.mesh.corner_material), self.lighting)


shading_inputs = dict(
    scene=scenes(),
    uv_image=uv_triangles(),
    extra=st.lists(barycentrics(), max_size=3),
)


# --- normals ------------------------------------------------------------------------------


@given(scene=scenes())
def test_normals_are_finite_and_unit_or_zero(scene):
    mesh = scene.mesh()
    faces = face_normals(mesh)
    assert np.all(np.isfinite(faces.normals)) and np.all(np.isfinite(faces.areas))
    assert np.all(faces.areas >= 0.0)
    lengths = np.linalg.norm(faces.normals, axis=1)
    np.testing.assert_allclose(lengths[faces.valid], 1.0, rtol=1e-12)
    assert np.all(lengths[~faces.valid] == 0.0)
    for weighting in ("UNIFORM", "AREA", "ANGLE"):
        for fallback in (None, scene.fallback):
            normals, fell_back = vertex_normals(mesh, weighting, faces, fallback=fallback)
            assert np.all(np.isfinite(normals)), weighting
            lengths = np.linalg.norm(normals, axis=1)
            expected_zero = fell_back if fallback is None else np.zeros_like(fell_back)
            np.testing.assert_allclose(lengths[~expected_zero], 1.0, rtol=1e-12, err_msg=weighting)
            assert np.all(lengths[expected_zero] == 0.0)


# --- every model: finite and within the equation's bounds ----------------------------------


@given(**shading_inputs)
def test_every_model_is_finite_and_within_its_bounds(scene, uv_image, extra):
    baked = Baked(scene)
    triangle, bary = samples_of(len(baked.triangles), uv_image, extra)
    vertex = baked.corner_colors()
    assert np.all(np.isfinite(vertex))
    assert np.all(vertex >= 0.0)
    vertex_bound = upper_bound(baked.materials, baked.lighting, baked.corner_points, baked.mesh.corner_material)
    assert np.all(vertex <= vertex_bound * (1 + 1e-6) + TINY)
    for model in MODEL_IDS:
        got = baked.shade(model, triangle, bary)
        assert got.shape == (len(triangle), 3) and got.dtype == np.float32
        assert np.all(np.isfinite(got)), model
        bound = baked.bound(model, triangle, bary)
        slack = 1e-6 * bound + TINY
        interpolates = MODELS[model].evaluated_at == "VERTEX"
        if interpolates:
            # Raster weights may dip below zero by the rasteriser's snap (1/256 texel):
            # interpolation then extrapolates the corner values by that much.
            slack = slack + 2.0 * np.maximum(-bary.min(axis=1), 0.0)[:, None] * bound
        low = got < (-slack if interpolates else 0.0)
        assert not low.any(), f"{model}: {got[low.any(axis=1)][:3]} below 0"
        high = got > bound + slack
        assert not high.any(), f"{model}: {got[high.any(axis=1)][:3]} above {bound[high.any(axis=1)][:3]}"


@given(**shading_inputs)
def test_fast_phong_is_within_its_tolerance_of_phong_on_any_mesh(scene, uv_image, extra):
    # The spec's promise (taylor_error.py): whatever the mesh, lights and camera.
    baked = Baked(scene)
    surface = replace(baked.surface, fast_phong_tolerance=1.0 / 255.0)
    triangle, bary = samples_of(len(baked.triangles), uv_image, extra)
    inside = bary.min(axis=1) >= 0.0  # raster weights may dip below 0 by the snap: extrapolated
    fast = MODELS["FAST_PHONG"].shader(surface)(triangle[inside], bary[inside]).astype(np.float64)
    phong = MODELS["PHONG"].shader(surface)(triangle[inside], bary[inside]).astype(np.float64)
    slack = 1e-6 * np.maximum(np.abs(phong), 1.0)  # both end in float32
    far = np.abs(fast - phong) > 1.0 / 255.0 + slack
    assert not far.any(), f"{np.count_nonzero(far.any(axis=1))} samples beyond 1/255: {fast[far][:3]} vs {phong[far][:3]}"


@given(**shading_inputs)
def test_flat_is_constant_over_each_face(scene, uv_image, extra):
    baked = Baked(scene)
    triangle, bary = samples_of(len(baked.triangles), uv_image, extra)
    got = baked.shade("FLAT", triangle, bary)
    face = baked.triangle_face[triangle]
    faces, first = np.unique(face, return_index=True)  # each face's first sample
    np.testing.assert_array_equal(got, got[first[np.searchsorted(faces, face)]])


@given(**shading_inputs)
def test_gouraud_takes_the_vertex_values_at_corners_and_stays_within_them(scene, uv_image, extra):
    baked = Baked(scene)
    corner_colors = baked.corner_colors()
    triangles = baked.triangles
    t = np.arange(len(triangles))
    for k in range(3):
        got = baked.shade("GOURAUD", t, np.tile(CORNERS[k], (len(t), 1)))
        np.testing.assert_array_equal(got, corner_colors[triangles[:, k]])
    triangle, bary = samples_of(len(triangles), uv_image, extra)
    inside = bary.min(axis=1) >= 0.0
    triangle, bary = triangle[inside], bary[inside]
    got = baked.shade("GOURAUD", triangle, bary)
    values = corner_colors[triangles[triangle]]  # (S, 3 corners, 3 channels)
    lo, hi = values.min(axis=1), values.max(axis=1)
    tolerance = 1e-6 * np.abs(values).max(axis=1) + TINY
    assert np.all(got >= lo - tolerance) and np.all(got <= hi + tolerance)


@given(scene=scenes())
def test_phong_equals_gouraud_at_the_vertices(scene):
    baked = Baked(scene)
    t = np.arange(len(baked.triangles))
    # PHONG renormalises the (unit) corner normal, which may move N·L off an exact 0 by
    # rounding, where the specular term jumps (spec = 0 where N·L <= 0): such corners are
    # skipped (see _fragile).
    mesh = baked.mesh
    fragile = _fragile(
        baked.materials, baked.lighting, baked.corner_points, baked.corner_normals, mesh.corner_material, scene.scale
    )
    for k in range(3):
        bary = np.tile(CORNERS[k], (len(t), 1))
        phong, gouraud = baked.shade("PHONG", t, bary), baked.shade("GOURAUD", t, bary)
        tolerance = 1e-6 * baked.bound("GOURAUD", t, bary) + TINY
        wrong = np.any(np.abs(phong - gouraud) > tolerance, axis=1) & ~fragile[baked.triangles[:, k]]
        assert not wrong.any(), f"corner {k} of triangles {t[wrong]}: PHONG {phong[wrong][0]}, GOURAUD {gouraud[wrong][0]}"


def test_a_vertex_whose_face_normals_cancel_keeps_its_fallback():
    # One triangle, once in each winding: its face normals are ±(0.367, 0.367, 0.855) and
    # sum to (-5.6e-17, 0, 1.1e-16) in floats, zero but for rounding. The spec: "a vertex
    # whose sum is zero keeps Blender's own vertex normal", here (0, 0, 1). Before
    # normals.CANCELLED the core gave (-0.447, 0, 0.894), the direction of the rounding
    # error, which a rotation of the mesh changed at will (found by
    # test_a_rigid_motion_of_the_whole_scene_changes_no_bake).
    mesh = mesh_of([(0.1, 0.2, 0.3), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)], [(0, 1, 2), (1, 0, 2)])
    fallback = np.tile([0.0, 0.0, 1.0], (3, 1))
    for weighting in ("UNIFORM", "AREA", "ANGLE"):
        normals, fell_back = vertex_normals(mesh, weighting, fallback=fallback)
        assert fell_back.all(), weighting
        np.testing.assert_array_equal(normals, fallback, err_msg=weighting)


# --- a rigid motion of the whole scene changes nothing -------------------------------------

NEAR = 1e-6  # dot products this close to a discontinuity (N·L = 0, a hard cone's edge) are skipped


def _fragile(m: Materials, lighting: Lighting, points, normals, rows, scale, n_dot_l=None) -> np.ndarray:
    """Evaluation points where the equation is discontinuous or ill-conditioned, so that a
    rounding-level change of the inputs may change the output by much: ``spec = 0`` where
    ``N·L ≤ 0`` jumps, a hard spot cone's edge, a light or the viewer (almost) at the point,
    ``L + V ≈ 0`` for BLINN. Only where the term concerned is not zero anyway; a zero
    normal (ambient only) stays zero under any motion and is not fragile."""
    blinn = m.specular_model[rows] == specular_index("BLINN")
    specular_k = m.ks[rows, None] * m.specular[rows]
    any_k = m.kd[rows, None] * m.diffuse[rows] + specular_k
    nonzero = np.linalg.norm(normals, axis=1) > 0.0
    fragile = np.zeros(len(points), bool)
    viewer = lighting.viewer
    if viewer.position is not None:
        to_viewer = np.asarray(viewer.position) - points
        viewer_distance = np.linalg.norm(to_viewer, axis=1)
        v = to_viewer / np.maximum(viewer_distance, 1e-300)[:, None]
    else:
        viewer_distance = np.full(len(points), np.inf)
        v = np.broadcast_to(np.asarray(viewer.direction) / np.linalg.norm(viewer.direction), points.shape)
    for j, light in enumerate(lighting.lights):
        il = np.asarray(light.color)
        shiny = np.any(specular_k * il > 0.0, axis=1) & nonzero
        lit = np.any(any_k * il > 0.0, axis=1) & nonzero
        if light.kind == "SUN":
            l = np.broadcast_to(np.asarray(light.axis) / np.linalg.norm(light.axis), points.shape)
        else:
            to_light = np.asarray(light.position) - points
            distance = np.linalg.norm(to_light, axis=1)
            fragile |= lit & (distance < 1e-4 * scale)
            l = to_light / np.maximum(distance, 1e-300)[:, None]
        cosine = np.einsum("ij,ij->i", normals, l) if n_dot_l is None else n_dot_l[j]
        fragile |= shiny & (np.abs(cosine) < NEAR)
        fragile |= shiny & (viewer_distance < 1e-4 * scale)
        fragile |= shiny & blinn & (np.linalg.norm(l + v, axis=1) < 1e-6)
        if light.kind == "SPOT":
            c = l @ (np.asarray(light.axis) / np.linalg.norm(light.axis))
            c0 = np.cos(min(light.spot_size, np.pi) / 2)
            width = (1 - c0) * min(max(light.spot_blend, 0.0), 1.0)
            if width < 1e-3:
                fragile |= lit & (c > c0 - NEAR) & (c < c0 + width + NEAR)
    return fragile


def cancelling_vertices(mesh: MeshArrays, weighting: str) -> np.ndarray:
    """Vertices whose face normals almost cancel, but not quite enough to fall back.

    With ``S = |Σ w_f·N_f|``: at most ``normals.CANCELLED`` (times the core's scale: 1, or
    the vertex's area for AREA) the vertex keeps its fallback, robustly for sums of
    rounding noise (~1e-16), which stay far below it; that case is *not* skipped. Near that
    threshold the choice may flip, and a little above it the normal's direction is
    ``noise / S``, which a high shininess amplifies past the tolerance: skipped up to
    ``S = 1e-6·Σ w_f``.
    """
    faces = face_normals(mesh)
    weights = faces.valid.astype(np.float64)[mesh.corner_face]
    if weighting == "AREA":
        weights = faces.areas[mesh.corner_face]
    elif weighting == "ANGLE":
        weights = weights * corner_angles(mesh)
    sums = np.zeros((mesh.vertex_count, 3))
    np.add.at(sums, mesh.corner_verts, faces.normals[mesh.corner_face] * weights[:, None])
    total = np.bincount(mesh.corner_verts, weights, minlength=mesh.vertex_count)
    core_scale = total if weighting == "AREA" else 1.0
    length = np.linalg.norm(sums, axis=1)
    return (length > 0.1 * CANCELLED * core_scale) & (length < 1e-6 * total)


def ill_conditioned_faces(mesh: MeshArrays, extent: float) -> np.ndarray:
    """Faces whose normal a rounding-level move of their corners may change visibly.

    Moving each corner by ``ε·extent`` (``extent``: the coordinates' size, translation
    included) turns the doubled area vector ``D`` by about ``ε·extent·perimeter / |D|``:
    skipped where that condition number exceeds 1e6 (a sliver, or a tiny face far from the
    origin). So are faces within a decade of the degenerate test's threshold
    (``|D| / scale`` against ``normals.DEGENERATE_SINE`` = 1e-6), which may flip either way.
    """
    out = np.zeros(mesh.face_count, bool)
    for f in range(mesh.face_count):
        start, size = mesh.face_starts[f], mesh.face_sizes[f]
        p = mesh.positions[mesh.corner_verts[start : start + size]]
        rel = p - p[0]
        nxt = np.roll(rel, -1, axis=0)
        if size == 3:
            doubled, scale = np.cross(rel[1], rel[2]), np.linalg.norm(rel[1]) * np.linalg.norm(rel[2])
        elif size == 4:
            doubled = np.cross(p[2] - p[0], p[3] - p[1])
            scale = np.linalg.norm(p[2] - p[0]) * np.linalg.norm(p[3] - p[1])
        else:
            doubled = np.cross(rel, nxt).sum(axis=0)
            scale = np.sum(np.linalg.norm(rel, axis=1) * np.linalg.norm(nxt, axis=1))
        length = np.linalg.norm(doubled)
        sine = length / scale if scale > 0 else 0.0
        perimeter = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1).sum()
        condition = extent * perimeter / length if length > 0 else 0.0
        out[f] = (1e-7 < sine < 1e-5) or (sine >= 1e-5 and condition > 1e6)
    return out


def fragile_samples(baked: Baked, model: str, triangle, bary, extent: float) -> np.ndarray:
    scene, mesh = baked.scene, baked.mesh
    ill = ill_conditioned_faces(mesh, extent)
    if MODELS[model].evaluated_at == "FACE_CENTROID":
        faces = face_normals(mesh)
        per_face = _fragile(
            baked.materials, baked.lighting, mesh.face_centroids, faces.normals, mesh.face_material, scene.scale
        )
        return (per_face | ill)[baked.triangle_face[triangle]]
    fragile = _fragile_interpolated(baked, model, triangle, bary)
    if scene.normal_source == "FACE_AVERAGE":
        # A vertex normal is as fragile as the faces around it.
        ill_vertex = np.zeros(mesh.vertex_count, bool)
        ill_vertex[mesh.corner_verts[ill[mesh.corner_face]]] = True
        cancelling = (cancelling_vertices(mesh, scene.weighting) | ill_vertex)[mesh.corner_verts]
        fragile |= cancelling[baked.triangles[triangle]].any(axis=1)
    return fragile


def _fragile_interpolated(baked: Baked, model: str, triangle, bary) -> np.ndarray:
    scene, materials, lighting = baked.scene, baked.materials, baked.lighting
    rows = baked.material[triangle]
    evaluated_at = MODELS[model].evaluated_at
    if evaluated_at == "VERTEX":
        per_corner = _fragile(
            materials, lighting, baked.corner_points, baked.corner_normals, baked.mesh.corner_material, scene.scale
        )
        # A sample's value is Σ b_k·c_k: only the corners it weighs can move it.
        return (per_corner[baked.triangles[triangle]] & (bary != 0.0)).any(axis=1)
    raw = interpolate(baked.corner_normals, baked.triangles, triangle, bary)
    if evaluated_at == "SAMPLE":
        points = interpolate(baked.corner_points, baked.triangles, triangle, bary)
        length = np.linalg.norm(raw, axis=1)
        unit = raw / np.maximum(length, 1e-300)[:, None]
        # Normals that (almost) cancel in the interpolation: their sum's direction is noise.
        corners = np.linalg.norm(baked.corner_normals[baked.triangles[triangle]], axis=2).max(axis=1)
        return _fragile(materials, lighting, points, unit, rows, scene.scale) | ((length < 1e-6 * corners) & (corners > 0))
    if evaluated_at != "HELD_AT_CENTROID":
        raise AssertionError(f"{model} is evaluated at {evaluated_at!r}, which this test does not know")
    # L, V, f_att at the centroid; N̂·L the Taylor polynomial of the triangle.
    n = baked.corner_normals[baked.triangles]  # (T, 3, 3)
    A, B, C = n[:, 1] - n[:, 0], n[:, 2] - n[:, 0], n.mean(axis=1)
    size = (A**2).sum(1) + (B**2).sum(1) + (C**2).sum(1)
    centroid = baked.corner_points[baked.triangles].mean(axis=1)
    n_dot_l = []
    for light in lighting.lights:
        if light.kind == "SUN":
            l = np.asarray(light.axis) / np.linalg.norm(light.axis)
        else:
            to_light = np.asarray(light.position) - centroid
            l = to_light / np.maximum(np.linalg.norm(to_light, axis=1), 1e-300)[:, None]
        coefficients = taylor_coefficients(A, B, C, l)[:, triangle]
        n_dot_l.append(evaluate(coefficients, bary[:, 1] - 1 / 3, bary[:, 2] - 1 / 3))
    fragile = _fragile(materials, lighting, centroid[triangle], C[triangle], rows, scene.scale, n_dot_l)
    # A normal field that (almost) vanishes at the centroid: the polynomial's coefficients
    # grow like 1/|C|², and so do their rounding errors.
    return fragile | ((C**2).sum(1) < 1e-6 * size)[triangle] & (size > 0)[triangle]


@given(**shading_inputs, rotation=rotations(), shift=vec3)
def test_a_rigid_motion_of_the_whole_scene_changes_no_bake(scene, uv_image, extra, rotation, shift):
    translation = shift * 10.0 * scene.scale
    moved_scene = scene.moved(rotation, translation)
    still, moved = Baked(scene), Baked(moved_scene)
    extent = np.abs(scene.positions).max() + np.linalg.norm(translation)
    ill = ill_conditioned_faces(still.mesh, extent)
    faces, moved_faces = face_normals(still.mesh), face_normals(moved.mesh)
    np.testing.assert_array_equal(faces.valid[~ill], moved_faces.valid[~ill])
    np.testing.assert_allclose(moved_faces.normals[~ill], (faces.normals @ rotation.T)[~ill], atol=1e-9)
    triangle, bary = samples_of(len(still.triangles), uv_image, extra)
    for model in MODEL_IDS:
        before, after = still.shade(model, triangle, bary), moved.shade(model, triangle, bary)
        tolerance = 1e-6 * still.bound(model, triangle, bary) + TINY
        wrong = np.any(np.abs(after - before) > tolerance, axis=1) & ~fragile_samples(still, model, triangle, bary, extent)
        assert not wrong.any(), (
            f"{model}: sample {np.flatnonzero(wrong)[0]} (triangle {triangle[wrong][0]}, weights {bary[wrong][0]}): "
            f"{before[wrong][0]} before, {after[wrong][0]} after"
        )


# --- the UV rasteriser -----------------------------------------------------------------------


def rasterize_all(uv: np.ndarray, width: int, height: int):
    raster = UVRaster(uv, width, height)
    chunks = list(raster.chunks())
    if not chunks:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    return (
        np.concatenate([c.texel for c in chunks]),
        np.concatenate([c.triangle for c in chunks]),
        np.concatenate([c.bary for c in chunks]),
    )


@given(tiling=square_tilings())
def test_a_triangulation_of_the_square_covers_every_texel_exactly_once(tiling):
    uv, width, height = tiling
    texel, _, _ = rasterize_all(uv, width, height)
    # Every texel centre ((i + ½)/W, (j + ½)/H) lies strictly inside the square.
    counts = np.bincount(texel, minlength=width * height)
    assert len(counts) == width * height
    bad = np.flatnonzero(counts != 1)
    assert not len(bad), f"texels {[(int(t % width), int(t // width)) for t in bad[:5]]} covered {counts[bad[:5]].tolist()} times"


@pytest.mark.xfail(
    strict=True,
    reason="raster snaps corners to 1/256 texel: a vertex closer than that to an edge of its own "
    "triangle can snap across it, and the triangulation then covers texels near that edge 2-3 times",
)
def test_a_sliver_thinner_than_the_snap_still_covers_each_texel_once():
    # A conforming triangulation of the square: the diagonal's lower triangle, and the upper
    # one split at P, 1e-9 above the diagonal (found by the property above before its
    # strategy was limited to tilings that survive snapping). On a 1×3 image P snaps to
    # (135, 404) in 1/256 texels, below the snapped diagonal (y = 405 there): triangles
    # 0, 1 and 3 all cover texel (0, 1), whose centre (0.5, 0.5) lies on the diagonal.
    p = (10 / 19, 10 / 19 + 1e-9)
    uv = np.array([[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), p], [(1, 1), (0, 1), p], [(0, 1), (0, 0), p]], float)
    texel, _, _ = rasterize_all(uv, 1, 3)
    assert np.bincount(texel, minlength=3).tolist() == [1, 1, 1]


triangle_corner = st.tuples(st.floats(-0.5, 1.5), st.floats(-0.5, 1.5))


@given(
    uv=st.lists(st.lists(triangle_corner, min_size=3, max_size=3), min_size=1, max_size=8).map(np.array),
    size=image_sizes,
)
def test_no_texel_outside_a_triangles_bounding_box_is_covered(uv, size):
    width, height = size
    texel, triangle, bary = rasterize_all(uv, width, height)
    assert np.all((texel >= 0) & (texel < width * height))
    # Each (triangle, texel) pair once.
    assert len(np.unique(triangle * width * height + texel)) == len(texel)
    centre = np.stack([(texel % width + 0.5) / width, (texel // width + 0.5) / height], 1)
    # Coverage is decided on corners snapped to 1/256 texel: the box grows by half a step.
    snap = 0.5 / SUBPIXEL / np.array([width, height])
    low, high = uv.min(axis=1)[triangle] - snap, uv.max(axis=1)[triangle] + snap
    outside = np.any((centre < low) | (centre > high), axis=1)
    assert not outside.any(), f"texel centres {centre[outside][:3]} outside their boxes"
    assert np.all(np.isfinite(bary))


# --- the screen rasteriser's depth test -----------------------------------------------------


@st.composite
def cameras(draw):
    rotation = draw(rotations())
    position = 6.0 * draw(vec3)
    world_to_camera = np.eye(4)
    world_to_camera[:3, :3] = rotation.T
    world_to_camera[:3, 3] = -rotation.T @ position
    half_width, half_height = 1.0 / draw(st.floats(0.1, 3.0)), 1.0 / draw(st.floats(0.1, 3.0))
    shift = draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5))
    return Camera(
        world_to_camera,
        perspective=draw(st.booleans()),
        frame=(shift[0] - half_width, shift[0] + half_width, shift[1] - half_height, shift[1] + half_height),
        width=draw(st.integers(1, 24)),
        height=draw(st.integers(1, 24)),
        near=draw(st.sampled_from([1e-3, 0.1, 1.0])),
    )


world_triangles = st.lists(st.lists(vec3.map(lambda v: 2.0 * v), min_size=3, max_size=3), min_size=1, max_size=6).map(
    np.array
)


@given(camera=cameras(), objects=st.lists(world_triangles, min_size=1, max_size=3))
def test_the_depth_test_keeps_each_pixel_once_and_the_nearest(camera, objects):
    samples = [rasterize(camera, triangles) for triangles in objects]
    pixels = camera.width * camera.height
    for s in samples:
        assert np.all((s.pixel >= 0) & (s.pixel < pixels))
        assert np.all(np.isfinite(s.depth)) and np.all(np.isfinite(s.bary))
        assert np.all(s.depth >= camera.near * (1 - 1e-9))  # what lies behind the near plane is clipped away
        assert len(np.unique(s.triangle * pixels + s.pixel)) == len(s.pixel)  # a triangle covers a pixel once
    winners, covered = nearest(samples)
    assert len(np.unique(covered)) == len(covered)
    every = np.concatenate([s.pixel for s in samples])
    np.testing.assert_array_equal(np.sort(covered), np.unique(every))
    won_pixel = np.concatenate([s.pixel[w] for s, w in zip(samples, winners, strict=True)])
    won_depth = np.concatenate([s.depth[w] for s, w in zip(samples, winners, strict=True)])
    np.testing.assert_array_equal(np.sort(won_pixel), np.sort(covered))
    nearest_depth = np.full(pixels, np.inf)
    np.minimum.at(nearest_depth, every, np.concatenate([s.depth for s in samples]))
    np.testing.assert_array_equal(won_depth, nearest_depth[won_pixel])



def test_the_ci_profile_is_derandomised_and_the_nightly_one_explores():
    # What the CI's property tests catch must not change between runs (a failure that comes
    # and goes is no signal); make fuzz explores with fresh random examples.
    from hypothesis import settings

    assert settings.get_profile("ci").derandomize and settings.get_profile("ci").database is None
    assert not settings.get_profile("nightly").derandomize
