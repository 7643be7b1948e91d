"""Cross-check against Mesa: our GOURAUD and FLAT next to fixed-function OpenGL lighting.

OpenGL 1.x lighting (glLight/glMaterial, glShadeModel) is per-vertex Blinn-Phong with the
colours interpolated linearly across each triangle: the spec's GOURAUD with the BLINN
specular model, written by other people in other code. Mesa's software renderer
(llvmpipe, through OSMesa: no display, no GPU) runs it in this process beside bpy.

The helpers hold the machinery: ``mesa_gl.py`` the OSMesa context, drawing, rendering and
feedback mode; ``fixed_function.py`` Blender's scene in fixed-function terms, every
convention difference mapped explicitly (in ``gl_lighting``) and listed in
docs/crosschecks.md, which also records the statistics these tests measure (they are
printed in the terminal summary too).

Setup: ``tools/setup_venv.sh`` installs Debian's ``libosmesa6`` and PyOpenGL into the
venv. When Mesa cannot be set up these tests fail, saying why; they skip only when
``SHADING_MODELS_SKIP_MESA=1``.
"""

from __future__ import annotations

import importlib
import math

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from fixed_function import local_viewer, prepare, specular_from_behind, spot_cone
from mesa_gl import draw_triangles, last_vertex_provokes, lit_colours, open_mesa, render
from scenes import colors, select_only
from sheets import object_view

WIDTH = 160  # preview width in pixels; the render's 4:3 aspect gives 120 rows

# Tolerances, each a few times the worst value measured (docs/crosschecks.md).
VERTEX_TOLERANCE = 2e-6  # GL's per-vertex colour (feedback) vs our Gouraud vertex colour
INTERIOR_TOLERANCE = 3e-6  # GL's smooth pixels vs our GOURAUD tile, away from silhouettes
BAND_TOLERANCE = 5e-5  # the same in the 1-pixel band along the silhouette
FLAT_TOLERANCE = 2e-6  # GL_FLAT pixels vs our FLAT tile, inside faces
EDGE_SHARE = 0.01  # share of pixels on triangle edges the two rasterisers may give to different triangles


@pytest.fixture(scope="module")
def mesa(request):
    gl = open_mesa()
    _report(request.config, f"renderer: {gl.renderer}, OpenGL {gl.version}")
    yield gl
    gl.destroy()


# --- statistics in the terminal summary ---------------------------------------------------------


class _Summary:
    def __init__(self):
        self.lines: list[str] = []

    def pytest_terminal_summary(self, terminalreporter):
        if self.lines:
            terminalreporter.write_sep("-", "Mesa cross-check (docs/crosschecks.md)")
            for line in self.lines:
                terminalreporter.write_line(line)


def _report(config, line: str) -> None:
    summary = config.pluginmanager.get_plugin("shading-models-mesa-summary")
    if summary is None:
        summary = _Summary()
        config.pluginmanager.register(summary, "shading-models-mesa-summary")
    summary.lines.append(line)


def _stats(values: np.ndarray) -> str:
    if not len(values):
        return "no pixels"
    return f"median {np.median(values):.2e}, p99 {np.percentile(values, 99):.2e}, max {values.max():.2e}"


# --- the scene ----------------------------------------------------------------------------------


def aim(obj, target=(0.0, 0.0, 0.0)) -> None:
    """Point a light's −Z axis at ``target`` (its +Z away from it)."""
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = Vector((0, 0, 1)).rotation_difference((obj.location - Vector(target)).normalized())


def build_scene(lights: str = "ALL", projection: str = "ORTHO"):
    """A rotated, non-uniformly scaled smooth UV sphere, a BLINN material, a camera
    (``projection``: ``"ORTHO"`` or ``"PERSP"``) off the axes, a 4:3 render.

    ``lights``: ``"ALL"`` (a point light, a spot and two suns, coloured, with attenuation)
    or ``"SUN"`` (a sun only: then lighting depends on the normal alone).
    """
    sphere = scenes.uv_sphere(segments=20, rings=10)
    blinn_setup(
        sphere, (0.4, -0.2, 0.3), (1.1, 1.0, 0.85), ambient=(0.3, 0.3, 0.4), attenuation=(1.0, 0.05, 0.02),
        ka=0.3, kd=0.55, ks=0.35, shininess=37.5, diffuse_color=(0.8, 0.5, 0.3), specular_color=(0.9, 0.95, 1.0),
    )
    scenes.sun((-0.5, -0.3, 1.0), color=(0.3, 0.35, 0.5), intensity=0.9)
    if lights == "ALL":
        scenes.point_light((2.0, -3.0, 3.0), color=(0.9, 0.8, 0.7), intensity=1.2)
        spot = scenes.point_light((-2.5, -2.0, 2.0), name="Spot", color=(0.4, 0.3, 0.2), kind="SPOT")
        spot.data.spot_size = math.radians(30.0)
        spot.data.spot_blend = 0.0
        aim(spot, (0.4, 0.3, 0.2))  # off-centre: the cone's edge crosses the sphere
        # A rim light 140° from the view: where it is just behind the surface, N·H is
        # still large (see specular_from_behind).
        scenes.sun((-0.1, 0.9, -0.1), name="Rim", color=(0.5, 0.5, 0.5))
    cam = scenes.camera((1.5, -4.0, 3.0), ortho=projection == "ORTHO")
    cam.data.ortho_scale = 3.2
    cam.data.lens = 40.0  # sensor 36 mm (fit AUTO: the larger side)
    render_and_select(sphere)
    return sphere


def blinn_setup(obj, rotation, scale, ambient, attenuation, **material) -> None:
    """``obj`` rotated and non-uniformly scaled, with one BLINN material; the scene's
    ambient light and attenuation (c0 >= 1: f_att <= 1, so the spec's min(1, ...), which GL
    lacks, is idle)."""
    obj.rotation_euler = rotation
    obj.scale = scale
    obj.data.materials.append(scenes.material("Blinn", specular_model="BLINN", **material))
    settings = bpy.context.scene.shading_models
    settings.ambient_color = ambient
    settings.ambient_intensity = 1.0
    settings.attenuation = attenuation


def render_and_select(obj) -> None:
    """A 400 × 300 render (4:3, square pixels); ``obj`` selected and active."""
    render = bpy.context.scene.render
    render.resolution_x, render.resolution_y = 400, 300
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    scenes.update()
    select_only(obj)


PHI = (1.0 + math.sqrt(5.0)) / 2.0
ICOSAHEDRON = (
    [(-1, PHI, 0), (1, PHI, 0), (-1, -PHI, 0), (1, -PHI, 0), (0, -1, PHI), (0, 1, PHI),
     (0, -1, -PHI), (0, 1, -PHI), (PHI, 0, -1), (PHI, 0, 1), (-PHI, 0, -1), (-PHI, 0, 1)],
    [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
     (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
     (8, 6, 7), (9, 8, 1)],
)


def frustum(apex=(0.35, 0.25, 1.4), base=1.0, z=-0.6, top=0.6):
    """A square frustum whose top is the base scaled toward ``apex``: planar trapezoid
    sides, whose mean of corners is not their area centroid. Outward-wound faces."""
    bottom = [(-base, -base, z), (base, -base, z), (base, base, z), (-base, base, z)]
    t = (top - apex[2]) / (z - apex[2])
    upper = [tuple(a + t * (b - a) for a, b in zip(apex, corner, strict=True)) for corner in bottom]
    faces = [(3, 2, 1, 0), (4, 5, 6, 7)] + [(i, (i + 1) % 4, 4 + (i + 1) % 4, 4 + i) for i in range(4)]
    return bottom + upper, faces


def big_faces_mesh(name="Facets"):
    """An icosahedron (20 triangles) and a frustum (6 quads) in one mesh, each face with
    its own cell of a UV grid (corners well inside it), so a face's texels are easy to find."""
    (ico_verts, ico_faces), (box_verts, box_faces) = ICOSAHEDRON, frustum()
    verts = [(0.42 * x - 0.75, 0.42 * y, 0.42 * z) for x, y, z in ico_verts]
    verts += [(0.45 * x + 0.8, 0.45 * y, 0.45 * z) for x, y, z in box_verts]
    faces = ico_faces + [tuple(len(ico_verts) + i for i in face) for face in box_faces]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    assert not mesh.validate()
    uv = mesh.uv_layers.new(name="UVMap")
    for face in mesh.polygons:
        column, row = face.index % UV_COLUMNS, face.index // UV_COLUMNS
        corners = UV_CORNERS[face.loop_total]
        for loop, (u, v) in zip(face.loop_indices, corners, strict=True):
            uv.data[loop].uv = ((column + u) / UV_COLUMNS, (row + v) / UV_ROWS)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


UV_COLUMNS, UV_ROWS = 6, 5
UV_CORNERS = {3: [(0.1, 0.1), (0.9, 0.1), (0.1, 0.9)], 4: [(0.1, 0.1), (0.9, 0.1), (0.9, 0.9), (0.1, 0.9)]}


def build_near_light_scene():
    """Big faces close to a point light and to a perspective camera, so that L, V and the
    light's distance change across every face; rotated and non-uniformly scaled."""
    obj = big_faces_mesh()
    blinn_setup(
        obj, (0.3, -0.2, 0.5), (1.1, 0.9, 1.0), ambient=(0.2, 0.2, 0.25), attenuation=(1.0, 0.1, 0.05),
        ka=0.3, kd=0.6, ks=0.5, shininess=12.0, diffuse_color=(0.7, 0.5, 0.35), specular_color=(1.0, 0.95, 0.9),
    )
    scenes.point_light((0.1, -1.1, 0.9), color=(1.0, 0.9, 0.8), intensity=1.0)
    cam = scenes.camera((0.6, -2.6, 1.5), look_at=(0.0, 0.0, 0.0))
    cam.data.lens = 24.0
    render_and_select(obj)
    return obj


def face_points(obj):
    """Per face, from bpy alone, in world space: the centroid (mean of its vertex positions),
    the unit face normal (Newell: the sum of consecutive corners' cross products), the last
    corner (GL_TRIANGLES' provoking vertex, for a triangle drawn in its own order), the
    area centroid (of a fan of triangles) and the mean of its corners' UVs (inside the
    face's UV cell)."""
    matrix = np.array(obj.matrix_world, np.float64)
    mesh = obj.data
    local = np.array([v.co for v in mesh.vertices], np.float64)
    world = local @ matrix[:3, :3].T + matrix[:3, 3]
    uv = mesh.uv_layers.active.data
    centroids, normals, last, by_area, uv_centres = [], [], [], [], []
    for face in mesh.polygons:
        corners = world[list(face.vertices)]
        newell = np.cross(corners, np.roll(corners, -1, axis=0)).sum(axis=0)
        centroids.append(corners.mean(axis=0))
        normals.append(newell / np.linalg.norm(newell))
        last.append(corners[-1])
        fan = [(corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1)]
        areas = np.array([np.linalg.norm(np.cross(b - a, c - a)) for a, b, c in fan])
        by_area.append(sum(w * (a + b + c) / 3.0 for w, (a, b, c) in zip(areas, fan, strict=True)) / areas.sum())
        uv_centres.append(np.mean([uv[loop].uv for loop in face.loop_indices], axis=0))
    return tuple(np.array(values) for values in (centroids, normals, last, by_area, uv_centres))


# --- the add-on's side ---------------------------------------------------------------------------


def addon(addon_module, name):
    return importlib.import_module(f"{addon_module.__name__}.addon.{name}")


def geometry(addon_module, obj):
    """World positions and loop triangles from bpy; our face-averaged normals (UNIFORM).

    The normals are the add-on's, so both sides light the same normals: this checks
    the lighting, interpolation and projection, not the normal averaging (which
    test_bake checks against a plain loop).
    """
    read, normals = addon(addon_module, "blender.scene"), addon(addon_module, "shading.normals")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = read.evaluated_mesh(obj, depsgraph)
    arrays = read.read_object(obj, mesh)
    faces = normals.face_normals(arrays.mesh)
    vertex_normals, _ = normals.vertex_normals(arrays.mesh, "UNIFORM", faces, fallback=arrays.fallback_normals)
    mesh.calc_loop_triangles()
    triangles = np.empty(len(mesh.loop_triangles) * 3, np.int32)
    mesh.loop_triangles.foreach_get("vertices", triangles)
    triangle_face = np.empty(len(mesh.loop_triangles), np.int32)
    mesh.loop_triangles.foreach_get("polygon_index", triangle_face)
    local = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", local)
    matrix = np.array(obj.matrix_world, np.float64)
    positions = local.reshape(-1, 3).astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    return positions, np.array(vertex_normals), triangles.reshape(-1, 3), triangle_face, np.array(faces.normals)


def our_tiles(addon_module, obj, models):
    preview, base, surface = (addon(addon_module, n) for n in ("targets.preview", "targets.base", "surface"))
    options = preview.PreviewOptions(models=tuple(models), resolution=WIDTH, samples=1)  # GL samples pixel centres
    return base.finish(preview.render(surface.gather(bpy.context, [obj]), options)).tiles


def our_vertex_colours(obj) -> np.ndarray:
    """Our GOURAUD per-vertex colours, through the bake operator (POINT domain, float)."""
    assert bpy.ops.shading_models.bake(model="GOURAUD", weighting="UNIFORM", color_type="FLOAT_COLOR") == {"FINISHED"}
    attribute = obj.data.color_attributes["Gouraud"]
    assert (attribute.domain, attribute.data_type) == ("POINT", "FLOAT_COLOR")
    return colors(obj.data, "Gouraud")[:, :3].astype(np.float64)


def our_flat_texels(obj, uv_centres, resolution=256) -> np.ndarray:
    """Our FLAT image bake, through the operator (float image): the texel under each UV point."""
    assert bpy.ops.shading_models.bake(
        model="FLAT", target="IMAGE", name="Flat check", resolution=resolution, float_image=True
    ) == {"FINISHED"}
    image = bpy.data.images["Flat check"]
    width, height = image.size
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(height, width, 4)  # row 0 at the bottom, as UV v = 0
    columns = np.floor(uv_centres[:, 0] * width).astype(int)
    rows = np.floor(uv_centres[:, 1] * height).astype(int)
    texels = pixels[rows, columns]
    np.testing.assert_array_equal(texels[:, 3], 1.0)
    return texels[:, :3].astype(np.float64)


def our_visible_triangles(addon_module, obj):
    """Our rasteriser's visible loop triangle at each covered pixel (flat pixel indices)."""
    preview, surface, screen = (addon(addon_module, n) for n in ("targets.preview", "surface", "shading.screen"))
    inputs = surface.gather(bpy.context, [obj])
    cam = preview.camera(inputs.scene, inputs.depsgraph, WIDTH)
    view = object_view(addon_module, obj, inputs, cam, surface.NormalOptions())
    (visible,), _ = screen.nearest([view.samples])
    return view.samples.pixel[visible], view.samples.triangle[visible]


# --- the GL side: Blender's scene in fixed-function terms ---------------------------------------


def split_pixels(ours: np.ndarray, theirs: np.ndarray):
    """Pixels both cover, minus a 1-pixel band along the silhouettes; and that band."""
    both = (ours[..., 3] > 0) & (theirs[..., 3] > 0)
    either = (ours[..., 3] > 0) | (theirs[..., 3] > 0)
    near_edge = ~both.copy()
    padded = np.pad(~both, 1, constant_values=True)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near_edge |= padded[1 + dy : 1 + dy + both.shape[0], 1 + dx : 1 + dx + both.shape[1]]
    interior = both & ~near_edge
    band = both & near_edge
    mismatch = either & ~both
    return interior, band, mismatch


def _same_as_neighbours(tile: np.ndarray) -> np.ndarray:
    """Pixels whose 8 neighbours have exactly their colour (inside one flat face)."""
    rgb = tile[..., :3]
    same = np.ones(rgb.shape[:2], bool)
    padded = np.pad(rgb, ((1, 1), (1, 1), (0, 0)), constant_values=-1.0)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= np.all(padded[1 + dy : 1 + dy + rgb.shape[0], 1 + dx : 1 + dx + rgb.shape[1]] == rgb, axis=2)
    return same


# --- the tests ------------------------------------------------------------------------------------


@pytest.mark.parametrize("projection", ["ORTHO", "PERSP"])
def test_gl_vertex_colours_equal_our_gouraud_vertex_colours(mesa, addon_module, request, projection):
    """Feedback mode: GL's lit colour of every vertex, no rasteriser involved."""
    sphere = build_scene("ALL", projection)
    scene = bpy.context.scene
    positions, normals, _, _, _ = geometry(addon_module, sphere)
    margin, inside, outside = spot_cone(scene, positions)
    assert margin > 1e-5 and inside > 10 and outside > 10, (margin, inside, outside)
    from_behind = specular_from_behind(scene, sphere.data.materials[0], positions, normals)
    assert from_behind > 0, "the scene should test the rule 'no specular where N·L <= 0'"
    ours = our_vertex_colours(sphere)
    assert ours.max() < 0.95, "GL clamps colours to [0, 1]: keep the scene below 1"
    assert ours.min() >= 0.0

    prepare(mesa, sphere, scene, WIDTH)
    GL = mesa.GL
    theirs = lit_colours(mesa, positions, normals)
    difference = np.abs(theirs - ours)
    # The scene exercises every term: lit and unlit vertices, inside and outside the spot.
    assert (ours.min(axis=1) < 0.15).any() and (ours.max(axis=1) > 0.6).any()
    _report(
        request.config,
        f"[{projection}] per-vertex colours, feedback vs bake ({len(positions)} vertices): "
        f"{_stats(difference.max(axis=1))}; {from_behind} of them would get a highlight from a light behind "
        "the surface under a literal reading of GL 1.x's f_i",
    )
    assert difference.max() < VERTEX_TOLERANCE

    # The check is sensitive to V: the other GL_LIGHT_MODEL_LOCAL_VIEWER setting (an eye
    # at the eye-space origin for ortho, an infinite viewer for perspective) moves the
    # highlights measurably.
    right = local_viewer(GL, projection)
    wrong = GL.GL_TRUE if right == GL.GL_FALSE else GL.GL_FALSE
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, wrong)
    other = lit_colours(mesa, positions, normals)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, right)
    wrong_viewer = np.abs(other - ours).max()
    _report(
        request.config,
        f"[{projection}] the same with GL_LIGHT_MODEL_LOCAL_VIEWER = {'GL_TRUE' if wrong == GL.GL_TRUE else 'GL_FALSE'} "
        f"(the wrong viewer): max {wrong_viewer:.2e}",
    )
    assert wrong_viewer > 1e-3


@pytest.mark.parametrize("projection", ["ORTHO", "PERSP"])
def test_gl_smooth_pixels_equal_our_gouraud_tile(mesa, addon_module, request, projection):
    """glShadeModel(GL_SMOOTH) rasterised by llvmpipe vs our GOURAUD preview tile.

    Perspective: both interpolate the vertex colours perspective-correctly (GL's
    default for colours in Mesa; our preview's barycentric weights are of world positions).
    """
    sphere = build_scene("ALL", projection)
    scene = bpy.context.scene
    positions, normals, triangles, _, _ = geometry(addon_module, sphere)
    ours = our_tiles(addon_module, sphere, {"GOURAUD"})["GOURAUD"]
    width, height = prepare(mesa, sphere, scene, WIDTH)
    assert ours.shape == (height, width, 4)
    theirs = render(mesa, width, height, lambda: draw_triangles(mesa, positions, normals, triangles), mesa.GL.GL_SMOOTH)
    covered = theirs[..., 3] > 0
    # A float colour buffer (no 8-bit quantisation): values off the 1/255 grid.
    levels = theirs[covered, :3] * 255.0
    assert np.abs(levels - np.round(levels)).max() > 0.01, "the GL colour buffer is not float"

    interior, band, mismatch = split_pixels(ours, theirs)
    difference = np.abs(ours[..., :3] - theirs[..., :3]).max(axis=2)
    _report(
        request.config,
        f"[{projection}] GL_SMOOTH vs GOURAUD tile {width}x{height}: {interior.sum()} interior pixels: {_stats(difference[interior])}; "
        f"silhouette band {band.sum()} pixels: {_stats(difference[band])}; "
        f"covered by one side only: {mismatch.sum()} pixels",
    )
    assert interior.sum() > 0.5 * covered.sum()
    assert difference[interior].max() < INTERIOR_TOLERANCE
    assert difference[band].max() < BAND_TOLERANCE
    # Coverage differs only at the silhouette, and there by at most a pixel's sliver.
    assert mismatch.sum() < 0.02 * covered.sum()


def test_gl_flat_is_the_provoking_vertex_colour(mesa, addon_module, request):
    """GL_FLAT colours a triangle with its provoking (last) vertex's lighting, at that
    vertex with that vertex's normal; our FLAT lights the face centroid with the face
    normal. GL's rule, rebuilt from our Gouraud vertex colours and our rasteriser's
    triangle per pixel, agrees with GL's pixels; the distance between the two rules is
    reported, not tested.

    (Mesa's feedback mode returns every vertex's own colour even under GL_FLAT, so the
    rule is checked on pixels.)
    """
    sphere = build_scene("ALL")
    scene = bpy.context.scene
    positions, normals, triangles, triangle_face, _ = geometry(addon_module, sphere)
    ours = our_vertex_colours(sphere)
    pixel, triangle = our_visible_triangles(addon_module, sphere)
    tiles = our_tiles(addon_module, sphere, {"FLAT"})
    width, height = prepare(mesa, sphere, scene, WIDTH)
    assert last_vertex_provokes(mesa)
    theirs = render(mesa, width, height, lambda: draw_triangles(mesa, positions, normals, triangles), mesa.GL.GL_FLAT)
    provoking = np.zeros((height * width, 4), np.float32)
    provoking[pixel, :3] = ours[triangles[triangle, 2]]
    provoking[pixel, 3] = 1.0
    provoking = provoking.reshape(height, width, 4)
    interior, band, mismatch = split_pixels(provoking, theirs)
    difference = np.abs(provoking[..., :3] - theirs[..., :3]).max(axis=2)
    inside = interior & _same_as_neighbours(provoking)
    edges = interior & ~inside
    flat = tiles["FLAT"]
    gap = np.abs(flat[..., :3] - theirs[..., :3]).max(axis=2)
    _report(
        request.config,
        f"GL_FLAT (vertex normals, all lights) vs our provoking-vertex image: {inside.sum()} pixels inside "
        f"triangles: {_stats(difference[inside])}; {edges.sum()} on triangle edges: "
        f"{(difference[edges] > VERTEX_TOLERANCE).sum()} differ; covered by one side only: {mismatch.sum()}",
    )
    _report(
        request.config,
        f"GL_FLAT vs our FLAT tile (centroid, face normal): a convention gap of {_stats(gap[interior])} "
        f"over {interior.sum()} pixels",
    )
    assert inside.sum() > 1000
    assert difference[inside].max() < VERTEX_TOLERANCE
    assert (difference[edges] > VERTEX_TOLERANCE).mean() < EDGE_SHARE
    assert gap[interior].max() > 100 * VERTEX_TOLERANCE, "the rules differ visibly on this scene"


def test_gl_flat_pixels_equal_our_flat_tile_under_a_sun(mesa, addon_module, request):
    """With a sun, an orthographic viewer and the face normal on all three corners, GL's
    provoking-vertex rule and our centroid rule light the same vector: the tiles agree."""
    sphere = build_scene("SUN")
    scene = bpy.context.scene
    positions, normals, triangles, triangle_face, face_normals = geometry(addon_module, sphere)
    ours = our_tiles(addon_module, sphere, {"FLAT"})["FLAT"]
    width, height = prepare(mesa, sphere, scene, WIDTH)
    per_triangle = face_normals[triangle_face]
    theirs = render(
        mesa, width, height, lambda: draw_triangles(mesa, positions, normals, triangles, per_triangle), mesa.GL.GL_FLAT
    )
    interior, band, mismatch = split_pixels(ours, theirs)
    difference = np.abs(ours[..., :3] - theirs[..., :3]).max(axis=2)
    # Inside the silhouette the faces' colours jump at every edge, where the two
    # rasterisers may give a pixel to different faces: those pixels are counted apart.
    inside_faces = interior & _same_as_neighbours(ours)
    edge_pixels = interior & ~inside_faces
    _report(
        request.config,
        f"GL_FLAT (face normals) vs FLAT tile under a sun: {inside_faces.sum()} pixels inside faces: "
        f"{_stats(difference[inside_faces])}; {edge_pixels.sum()} pixels on face edges: "
        f"{(difference[edge_pixels] > FLAT_TOLERANCE).sum()} differ; silhouette band {band.sum()}: "
        f"{_stats(difference[band])}; covered by one side only: {mismatch.sum()}",
    )
    assert inside_faces.sum() > 1000
    assert difference[inside_faces].max() < FLAT_TOLERANCE
    assert (difference[edge_pixels] > FLAT_TOLERANCE).mean() < EDGE_SHARE


def test_our_flat_is_lit_at_the_face_centroid_with_the_face_normal(mesa, request):
    """A point light and a perspective camera close to big faces: L, V and the distance
    change across each face, so where FLAT is evaluated shows. Our FLAT image bake (through
    the operator) equals, on every face, GL's lighting of one point at the face's centroid
    with the face normal (feedback mode) and the spec's equation written out in scenes.py.
    Lit at the provoking vertex (GL_FLAT's point), even with the same normal, or at the
    area centroid, the faces would have other colours, and the test tells them apart."""
    obj = build_near_light_scene()
    scene = bpy.context.scene
    material = obj.data.materials[0]
    centroids, face_normals, last_corners, area_centroids, uv_centres = face_points(obj)
    for part in (slice(0, len(ICOSAHEDRON[1])), slice(len(ICOSAHEDRON[1]), None)):  # each solid's faces
        outward = np.einsum("ij,ij->i", face_normals[part], centroids[part] - centroids[part].mean(axis=0))
        assert (outward > 0).all(), "the faces are wound outward"
    ours = our_flat_texels(obj, uv_centres)
    assert 0.0 <= ours.min() and ours.max() < 0.95, "GL clamps colours to [0, 1]: keep the scene below 1"

    prepare(mesa, obj, scene, WIDTH)
    at_centroid = lit_colours(mesa, centroids, face_normals)
    at_provoking = lit_colours(mesa, last_corners, face_normals)  # the same normal: only the position moves
    written_out = np.array([scenes.reference_color(scene, material, Vector(c), Vector(n)) for c, n in zip(centroids, face_normals, strict=True)])

    light = np.array(next(o for o in scene.objects if o.type == "LIGHT").matrix_world.translation)
    lit = np.einsum("ij,ij->i", face_normals, light - centroids) > 0  # the same sign all over a planar face
    to_gl = np.abs(ours - at_centroid).max(axis=1)
    to_spec = np.abs(ours - written_out).max(axis=1)
    off_centre = np.abs(ours - at_provoking).max(axis=1)
    # The area centroid is another point than the mean of the corners on trapezoids.
    trapezoids = lit & (np.linalg.norm(area_centroids - centroids, axis=1) > 1e-2)
    off_area = np.abs(ours - lit_colours(mesa, area_centroids, face_normals)).max(axis=1)
    _report(
        request.config,
        f"FLAT image bake vs GL at the centroid with the face normal, point light and perspective ({len(ours)} faces, "
        f"{lit.sum()} lit): lit faces {_stats(to_gl[lit])}, all {_stats(to_gl)}; vs the spec written out: {_stats(to_spec)}; "
        f"vs GL at the provoking vertex, lit faces: {_stats(off_centre[lit])}, smallest {off_centre[lit].min():.2e}; "
        f"vs GL at the area centroid, {trapezoids.sum()} lit trapezoids: smallest {off_area[trapezoids].min():.2e}",
    )
    assert lit.sum() >= 8 and (~lit).sum() >= 3
    assert to_gl.max() < VERTEX_TOLERANCE
    assert to_spec.max() < 1e-5  # mathutils works in float32
    # Away from the centroid every lit face has another colour: the test can tell the two rules apart.
    assert off_centre[lit].min() > 1000 * VERTEX_TOLERANCE
    np.testing.assert_allclose(at_provoking[~lit], at_centroid[~lit], atol=VERTEX_TOLERANCE)  # ambient only
    # And it is the mean of the corners, not the area centroid.
    assert trapezoids.sum() >= 2 and off_area[trapezoids].min() > 100 * VERTEX_TOLERANCE
