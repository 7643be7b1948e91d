"""Cross-check against Mesa: our GOURAUD and FLAT next to fixed-function OpenGL lighting.

OpenGL 1.x lighting (glLight/glMaterial, glShadeModel) is per-vertex Blinn-Phong with the
colours interpolated linearly across each triangle: the spec's GOURAUD with the BLINN
specular model, written by other people in other code. Mesa's software renderer
(llvmpipe, through OSMesa: no display, no GPU) runs it in this process beside bpy.

Every convention difference is mapped explicitly in :func:`gl_lighting` and listed in
docs/crosschecks.md, which also records the statistics these tests measure (they are
printed in the terminal summary too).

Setup: ``tools/setup_venv.sh`` installs Debian's ``libosmesa6`` and PyOpenGL into the
venv. When Mesa cannot be set up these tests fail, saying why; they skip only when
``SHADING_MODELS_SKIP_MESA=1``.
"""

from __future__ import annotations

import ctypes
import importlib
import math
import os
import sys

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes
from scenes import colors, select_only

SKIP_VARIABLE = "SHADING_MODELS_SKIP_MESA"
WIDTH = 160  # preview width in pixels; the render's 4:3 aspect gives 120 rows
MAX_GL_LIGHTS = 8
GL_MAX_SHININESS = 128.0

# Tolerances, each a few times the worst value measured (docs/crosschecks.md).
VERTEX_TOLERANCE = 2e-6  # GL's per-vertex colour (feedback) vs our Gouraud vertex colour
INTERIOR_TOLERANCE = 3e-6  # GL's smooth pixels vs our GOURAUD tile, away from silhouettes
BAND_TOLERANCE = 5e-5  # the same in the 1-pixel band along the silhouette
FLAT_TOLERANCE = 2e-6  # GL_FLAT pixels vs our FLAT tile, inside faces
EDGE_SHARE = 0.01  # share of pixels on triangle edges the two rasterisers may give to different triangles


# --- Mesa through PyOpenGL ------------------------------------------------------------------


class Mesa:
    """One OSMesa context (software llvmpipe) with a float RGBA colour buffer."""

    def __init__(self):
        _load_osmesa()
        os.environ["PYOPENGL_PLATFORM"] = "osmesa"
        imported = sys.modules.get("OpenGL.platform")
        if imported is not None and type(imported.PLATFORM).__name__ != "OSMesaPlatform":
            raise RuntimeError(f"PyOpenGL was imported with another platform ({type(imported.PLATFORM).__name__})")
        from OpenGL import GL, osmesa
        from OpenGL.raw.GL.VERSION import GL_1_0

        self.GL, self.osmesa, self.raw = GL, osmesa, GL_1_0
        self.context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not self.context:
            raise RuntimeError("OSMesaCreateContextExt returned no context")
        self._buffer = None
        self.make_current(4, 4)
        self.renderer = GL.glGetString(GL.GL_RENDERER).decode()
        self.version = GL.glGetString(GL.GL_VERSION).decode()

    def make_current(self, width: int, height: int) -> None:
        """Bind a fresh float colour buffer of this size (also re-binds before each use)."""
        self._buffer = (ctypes.c_float * (width * height * 4))()
        if not self.osmesa.OSMesaMakeCurrent(self.context, self._buffer, self.GL.GL_FLOAT, width, height):
            raise RuntimeError("OSMesaMakeCurrent failed")
        self.GL.glViewport(0, 0, width, height)

    def read_pixels(self, width: int, height: int) -> np.ndarray:
        """glReadPixels as GL_FLOAT RGBA: (H, W, 4), row 0 at the bottom (as our tiles)."""
        pixels = np.zeros((height, width, 4), np.float32)
        self.GL.glPixelStorei(self.GL.GL_PACK_ALIGNMENT, 1)
        self.raw.glReadPixels(0, 0, width, height, self.GL.GL_RGBA, self.GL.GL_FLOAT, pixels.ctypes.data_as(ctypes.c_void_p))
        return pixels

    def feedback(self, draw, size: int) -> list[float]:
        """Run ``draw()`` in feedback mode (GL_3D_COLOR); the buffer's used part.

        PyOpenGL 3.1.10's wrapped glRenderMode fails in feedback mode, so the raw
        bindings are used with a ctypes buffer.
        """
        GL = self.GL
        buffer = (ctypes.c_float * size)()
        self.raw.glFeedbackBuffer(size, GL.GL_3D_COLOR, buffer)
        self.raw.glRenderMode(GL.GL_FEEDBACK)
        draw()
        count = self.raw.glRenderMode(GL.GL_RENDER)
        if count < 0:
            raise RuntimeError(f"the feedback buffer of {size} floats overflowed")
        return list(buffer[:count])

    def destroy(self) -> None:
        self.osmesa.OSMesaDestroyContext(self.context)


def _load_osmesa() -> None:
    """Load libOSMesa by the names PyOpenGL's osmesa platform tries (it logs, not raises,
    when none loads, and fails later with a confusing error)."""
    for name in ["libOSMesa.so"] + [f"libOSMesa.so.{i}" for i in range(9, -1, -1)]:
        try:
            ctypes.CDLL(name)
            return
        except OSError:
            continue
    raise RuntimeError("libOSMesa cannot be loaded (Debian package libosmesa6)")


@pytest.fixture(scope="module")
def mesa(request):
    if os.environ.get(SKIP_VARIABLE) == "1":
        pytest.skip(f"{SKIP_VARIABLE}=1: the Mesa cross-check is switched off")
    try:
        gl = Mesa()
    except Exception as error:  # ImportError, OSError, RuntimeError: all mean "no Mesa"
        pytest.fail(
            f"Mesa's software OpenGL is not usable here: {type(error).__name__}: {error}. "
            "tools/setup_venv.sh installs it (apt: libosmesa6; pip: PyOpenGL) - run `make venv`; "
            f"set {SKIP_VARIABLE}=1 to skip these tests.",
            pytrace=False,
        )
    if "llvmpipe" not in gl.renderer and "softpipe" not in gl.renderer:
        pytest.fail(f"OSMesa runs on '{gl.renderer}', not Mesa's software rasteriser", pytrace=False)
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
    sphere.rotation_euler = (0.4, -0.2, 0.3)
    sphere.scale = (1.1, 1.0, 0.85)
    sphere.data.materials.append(
        scenes.material(
            "Blinn", ka=0.3, kd=0.55, ks=0.35, shininess=37.5, diffuse_color=(0.8, 0.5, 0.3),
            specular_color=(0.9, 0.95, 1.0), specular_model="BLINN",
        )
    )
    scene = bpy.context.scene
    scene.shading_models.ambient_color = (0.3, 0.3, 0.4)
    scene.shading_models.ambient_intensity = 1.0
    scene.shading_models.attenuation = (1.0, 0.05, 0.02)  # c0 >= 1: f_att <= 1, min(1, ...) is idle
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
    scene.render.resolution_x, scene.render.resolution_y = 400, 300
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    scenes.update()
    select_only(sphere)
    return sphere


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
    options = preview.PreviewOptions(models=tuple(models), resolution=WIDTH)
    return base.finish(preview.render(surface.gather(bpy.context, [obj]), options)).tiles


def our_vertex_colours(obj) -> np.ndarray:
    """Our GOURAUD per-vertex colours, through the bake operator (POINT domain, float)."""
    assert bpy.ops.shading_models.bake(model="GOURAUD", weighting="UNIFORM", color_type="FLOAT_COLOR") == {"FINISHED"}
    attribute = obj.data.color_attributes["Gouraud"]
    assert (attribute.domain, attribute.data_type) == ("POINT", "FLOAT_COLOR")
    return colors(obj.data, "Gouraud")[:, :3].astype(np.float64)


def our_visible_triangles(addon_module, obj):
    """Our rasteriser's visible loop triangle at each covered pixel (flat pixel indices)."""
    preview, surface, screen = (addon(addon_module, n) for n in ("targets.preview", "surface", "shading.screen"))
    inputs = surface.gather(bpy.context, [obj])
    cam = preview.camera(inputs.scene, inputs.depsgraph, WIDTH)
    view = preview.object_view(obj, inputs, cam, surface.NormalOptions())
    (visible,), _ = screen.nearest([view.samples])
    return view.samples.pixel[visible], view.samples.triangle[visible]


# --- the GL side: Blender's scene in fixed-function terms ---------------------------------------


def gl_view(scene):
    """Blender's camera as GL's view volume and modelview matrix.

    Returns ``(kind, (half_x, half_y, near, far), view, (width, height))``: for ORTHO the
    half sizes of glOrtho's box, for PERSP those of glFrustum's near rectangle.
    """
    cam = scene.camera
    data = cam.data
    assert data.shift_x == 0 and data.shift_y == 0 and data.type in ("ORTHO", "PERSP")
    render = scene.render
    aspect = (render.resolution_y * render.pixel_aspect_y) / (render.resolution_x * render.pixel_aspect_x)
    width, height = WIDTH, max(int(round(WIDTH * aspect)), 1)
    near, far = data.clip_start, data.clip_end
    if data.type == "ORTHO":
        half = data.ortho_scale / 2.0  # across the larger image side
    else:
        assert data.sensor_fit == "AUTO"
        half = near * data.sensor_width / (2.0 * data.lens)  # the sensor across the larger side
    half_x, half_y = (half, half * height / width) if width >= height else (half * width / height, half)
    view = np.linalg.inv(np.array(cam.matrix_world, np.float64))  # camera looks down -Z, +Y up: GL's eye space
    return data.type, (half_x, half_y, near, far), view, (width, height)


def gl_lighting(gl: Mesa, scene, material, kind, volume, view) -> None:
    """Projection, modelview, lights and material, each convention mapped (docs/crosschecks.md)."""
    GL = gl.GL
    half_x, half_y, near, far = volume
    GL.glMatrixMode(GL.GL_PROJECTION)
    GL.glLoadIdentity()
    if kind == "ORTHO":
        GL.glOrtho(-half_x, half_x, -half_y, half_y, near, far)
    else:
        GL.glFrustum(-half_x, half_x, -half_y, half_y, near, far)
    GL.glMatrixMode(GL.GL_MODELVIEW)
    # GL takes column-major matrices: numpy's row-major view, transposed. Lights are
    # given in world space now, transformed to eye space by GL with this matrix.
    GL.glLoadMatrixd(np.ascontiguousarray(view.T).ravel())
    GL.glEnable(GL.GL_LIGHTING)
    GL.glDisable(GL.GL_NORMALIZE)  # our normals are unit and the modelview is a rotation
    GL.glDisable(GL.GL_COLOR_MATERIAL)
    # Orthographic camera: our V is the camera's +Z everywhere, which is GL's infinite
    # viewer (V = (0, 0, 1) in eye space). GL's local viewer puts the eye at the eye-space
    # origin, the camera's position: our V for a perspective camera.
    GL.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, local_viewer(GL, kind))
    GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, GL.GL_FALSE)
    GL.glLightModeli(GL.GL_LIGHT_MODEL_COLOR_CONTROL, GL.GL_SINGLE_COLOR)
    settings = scene.shading_models
    ia = [c * settings.ambient_intensity for c in settings.ambient_color]
    # Ambient: GL adds a_cm·a_cs (global) + Σ a_cm·a_cli (per light). Per-light ambient 0,
    # global ambient Ia, material ambient ka·Od: together ka·Od·Ia.
    GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (*ia, 1.0))
    s = material.shading_models
    if s.specular_model != "BLINN":
        raise AssertionError("fixed-function GL has Blinn's (N·H)^n only: use the BLINN specular model")
    if s.shininess > GL_MAX_SHININESS:
        raise AssertionError(f"GL_SHININESS is at most {GL_MAX_SHININESS}")
    od, os_ = Vector(s.diffuse_color), Vector(s.specular_color)
    face = GL.GL_FRONT_AND_BACK
    GL.glMaterialfv(face, GL.GL_AMBIENT, (*(s.ka * od), 1.0))
    GL.glMaterialfv(face, GL.GL_DIFFUSE, (*(s.kd * od), 1.0))  # its alpha is the lit alpha
    GL.glMaterialfv(face, GL.GL_SPECULAR, (*(s.ks * os_), 1.0))
    GL.glMaterialfv(face, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))
    GL.glMaterialf(face, GL.GL_SHININESS, s.shininess)
    c0, c1, c2 = settings.attenuation
    if c0 < 1.0 or c1 < 0.0 or c2 < 0.0:
        raise AssertionError("GL's attenuation has no min(1, ...): keep c0 >= 1 and c1, c2 >= 0 so f_att <= 1")
    lights = [obj for obj in scene.objects if obj.type == "LIGHT" and obj.visible_get()]
    assert len(lights) <= MAX_GL_LIGHTS
    for index in range(MAX_GL_LIGHTS):
        GL.glDisable(GL.GL_LIGHT0 + index)
    for index, obj in enumerate(lights):
        light, data = GL.GL_LIGHT0 + index, obj.data
        il = Vector(data.color) * data.shading_models.intensity
        axis = obj.matrix_world.col[2].xyz.normalized()
        GL.glEnable(light)
        GL.glLightfv(light, GL.GL_AMBIENT, (0.0, 0.0, 0.0, 1.0))
        GL.glLightfv(light, GL.GL_DIFFUSE, (*il, 1.0))
        GL.glLightfv(light, GL.GL_SPECULAR, (*il, 1.0))
        if data.type == "SUN":
            # w = 0: a directional light toward +axis; GL never attenuates it (our f_att = 1).
            GL.glLightfv(light, GL.GL_POSITION, (*axis, 0.0))
            GL.glLightf(light, GL.GL_SPOT_CUTOFF, 180.0)
            continue
        if data.type not in ("POINT", "SPOT"):
            raise AssertionError(f"no GL mapping for a {data.type} light")
        GL.glLightfv(light, GL.GL_POSITION, (*obj.matrix_world.translation, 1.0))
        GL.glLightf(light, GL.GL_CONSTANT_ATTENUATION, c0)
        GL.glLightf(light, GL.GL_LINEAR_ATTENUATION, c1)
        GL.glLightf(light, GL.GL_QUADRATIC_ATTENUATION, c2)
        if data.type == "SPOT":
            # GL: inside the cone (cos ≥ cos cutoff) (cos)^exponent. Exponent 0 is a hard
            # cone, our spot_blend = 0; a blended edge (smoothstep) has no GL form.
            if data.spot_blend != 0.0 or data.spot_size > math.pi:
                raise AssertionError("GL spots: spot_blend 0 and spot_size <= 180° only")
            GL.glLightfv(light, GL.GL_SPOT_DIRECTION, tuple(-axis))
            GL.glLightf(light, GL.GL_SPOT_CUTOFF, math.degrees(data.spot_size / 2.0))
            GL.glLightf(light, GL.GL_SPOT_EXPONENT, 0.0)
        else:
            GL.glLightf(light, GL.GL_SPOT_CUTOFF, 180.0)


def spot_cone(scene, positions: np.ndarray) -> tuple[float, int, int]:
    """Smallest |cos(angle to the spot axis) − cos(half cone)| over the vertices (the cone
    test must not be decided by rounding), and the vertices inside and outside the cones."""
    margin, inside, outside = math.inf, 0, 0
    for obj in scene.objects:
        if obj.type == "LIGHT" and obj.data.type == "SPOT":
            to_point = positions - np.array(obj.matrix_world.translation)
            cosine = to_point @ -np.array(obj.matrix_world.col[2].xyz.normalized())
            cosine /= np.linalg.norm(to_point, axis=1)
            edge = math.cos(obj.data.spot_size / 2.0)
            margin = min(margin, float(np.abs(cosine - edge).min()))
            inside, outside = inside + int((cosine > edge).sum()), outside + int((cosine <= edge).sum())
    return margin, inside, outside


def specular_from_behind(scene, material, positions: np.ndarray, normals: np.ndarray) -> int:
    """Vertices where some light is behind the surface (N·L < 0) while (N·H)^n would still
    add a visible highlight: the GL 1.x spec's f_i ("1 if n·VP ≠ 0") read literally would
    light them; our spec and Mesa (ARB_vertex_program's LIT) give no specular there."""
    s = material.shading_models
    cam = scene.camera
    if cam.data.type == "ORTHO":
        view = np.broadcast_to(np.array(cam.matrix_world.col[2].xyz.normalized()), positions.shape)
    else:
        view = np.array(cam.matrix_world.translation) - positions
        view = view / np.linalg.norm(view, axis=1)[:, None]
    count = np.zeros(len(positions), bool)
    for obj in scene.objects:
        if obj.type != "LIGHT":
            continue
        if obj.data.type == "SUN":
            to_light = np.broadcast_to(np.array(obj.matrix_world.col[2].xyz.normalized()), positions.shape)
        else:
            to_light = np.array(obj.matrix_world.translation) - positions
            to_light = to_light / np.linalg.norm(to_light, axis=1)[:, None]
        half = to_light + view
        half /= np.linalg.norm(half, axis=1)[:, None]
        n_dot_l = np.einsum("ij,ij->i", normals, to_light)
        n_dot_h = np.einsum("ij,ij->i", normals, half)
        count |= (n_dot_l < 0) & (s.ks * np.maximum(n_dot_h, 0.0) ** s.shininess > 1e-3)
    return int(count.sum())


def local_viewer(GL, kind: str) -> int:
    """GL_LIGHT_MODEL_LOCAL_VIEWER for our V: infinite (GL_FALSE) for ortho, the eye for perspective."""
    return GL.GL_FALSE if kind == "ORTHO" else GL.GL_TRUE


def prepare(gl: Mesa, obj, scene):
    kind, volume, view, (width, height) = gl_view(scene)
    gl.make_current(width, height)
    gl_lighting(gl, scene, obj.data.materials[0], kind, volume, view)
    return width, height


def draw_triangles(gl: Mesa, positions, normals, triangles, per_corner_normals=None) -> None:
    """GL_TRIANGLES in the loop triangles' corner order; the last corner is GL's provoking vertex."""
    GL = gl.GL
    GL.glBegin(GL.GL_TRIANGLES)
    for t, corners in enumerate(triangles):
        for v in corners:
            GL.glNormal3dv(normals[v] if per_corner_normals is None else per_corner_normals[t])
            GL.glVertex3dv(positions[v])
    GL.glEnd()


def render(gl: Mesa, width, height, draw, shade_model) -> np.ndarray:
    GL = gl.GL
    GL.glShadeModel(shade_model)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LESS)
    GL.glClearColor(0.0, 0.0, 0.0, 0.0)
    GL.glClearDepth(1.0)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    draw()
    GL.glFinish()
    assert GL.glGetError() == GL.GL_NO_ERROR
    return gl.read_pixels(width, height)


def parse_feedback(values: list[float], token: int, per_item: int) -> np.ndarray:
    """Feedback records of one kind → (K, per_item) floats (GL_3D_COLOR: x, y, z, r, g, b, a)."""
    items, k = [], 0
    while k < len(values):
        assert int(values[k]) == token, f"unexpected feedback token {values[k]} at {k}"
        items.append(values[k + 1 : k + 1 + per_item])
        k += 1 + per_item
    return np.array(items, np.float64)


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


def last_vertex_provokes(gl: Mesa) -> bool:
    return gl.GL.glGetIntegerv(gl.GL.GL_PROVOKING_VERTEX) == gl.GL.GL_LAST_VERTEX_CONVENTION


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

    prepare(mesa, sphere, scene)
    GL = mesa.GL

    def points():
        GL.glBegin(GL.GL_POINTS)
        for v in range(len(positions)):
            GL.glNormal3dv(normals[v])
            GL.glVertex3dv(positions[v])
        GL.glEnd()

    records = parse_feedback(mesa.feedback(points, 8 * len(positions) + 16), int(GL.GL_POINT_TOKEN), 7)
    assert len(records) == len(positions), "every vertex lies inside the view volume"
    theirs = records[:, 3:6]
    np.testing.assert_array_equal(records[:, 6], 1.0)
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
    other = parse_feedback(mesa.feedback(points, 8 * len(positions) + 16), int(GL.GL_POINT_TOKEN), 7)[:, 3:6]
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
    width, height = prepare(mesa, sphere, scene)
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
    width, height = prepare(mesa, sphere, scene)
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
    width, height = prepare(mesa, sphere, scene)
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
