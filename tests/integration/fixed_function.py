"""Blender's scene in OpenGL 1.x fixed-function terms: camera → glOrtho/glFrustum and the
modelview, lights → glLight, the material → glMaterial, each convention mapped as
docs/crosschecks.md lists it (a test helper, imported like ``scenes.py``).

What has no fixed-function form is refused (AssertionError): the PHONG specular model,
shininess above 128, blended spot edges, lights other than point, spot and sun, and
attenuation whose denominator could fall below 1 (GL has no ``min(1, …)``).
"""

from __future__ import annotations

import math

import numpy as np
from mathutils import Vector

import scenes
from mesa_gl import Mesa

MAX_GL_LIGHTS = 8
GL_MAX_SHININESS = 128.0


def gl_view(scene, width: int):
    """Blender's camera as GL's view volume and modelview matrix, for an image ``width``
    pixels wide (the height follows the render's aspect).

    Returns ``(kind, (half_x, half_y, near, far), view, (width, height))``: for ORTHO the
    half sizes of glOrtho's box, for PERSP those of glFrustum's near rectangle.
    """
    cam = scene.camera
    data = cam.data
    assert data.shift_x == 0 and data.shift_y == 0 and data.type in ("ORTHO", "PERSP")
    render = scene.render
    aspect = (render.resolution_y * render.pixel_aspect_y) / (render.resolution_x * render.pixel_aspect_x)
    height = max(int(round(width * aspect)), 1)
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
    od, os_ = scenes.diffuse_colour(material), Vector(s.specular_color)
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


def prepare(gl: Mesa, obj, scene, width: int) -> tuple[int, int]:
    """Bind a colour buffer for the camera's view ``width`` pixels wide and set up the
    projection, modelview, lights and ``obj``'s first material; the buffer's (width, height)."""
    kind, volume, view, (width, height) = gl_view(scene, width)
    gl.make_current(width, height)
    gl_lighting(gl, scene, obj.data.materials[0], kind, volume, view)
    return width, height

