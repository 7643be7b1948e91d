"""Mesa's software OpenGL (OSMesa, llvmpipe) in this process, beside bpy, through PyOpenGL.

A test helper, imported like ``scenes.py``: the context (a float RGBA colour buffer, no
display, no GPU), immediate-mode drawing, rendering with the depth test, and feedback
mode, which returns GL's lit colour of every vertex without rasterising. Blender's scene
in fixed-function terms (camera, lights, material) is ``fixed_function.py``.

How it is set up and why (PyOpenGL's ``osmesa`` platform, the raw bindings that feedback
mode needs): docs/crosschecks.md. ``tools/setup_venv.sh`` installs Debian's
``libosmesa6`` and PyOpenGL; :func:`open_mesa` fails the tests, saying why, when they are
missing, and skips them only when ``SHADING_MODELS_SKIP_MESA=1``.
"""

from __future__ import annotations

import ctypes
import os
import sys

import numpy as np
import pytest

SKIP_VARIABLE = "SHADING_MODELS_SKIP_MESA"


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


def open_mesa() -> Mesa:
    """A Mesa context on the software rasteriser; skips or fails the test as the module says."""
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
        gl.destroy()
        pytest.fail(f"OSMesa runs on '{gl.renderer}', not Mesa's software rasteriser", pytrace=False)
    return gl


# --- drawing -------------------------------------------------------------------------------------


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


def draw_points(gl: Mesa, positions, normals) -> None:
    """One GL_POINTS vertex per position, with its normal."""
    GL = gl.GL
    GL.glBegin(GL.GL_POINTS)
    for position, normal in zip(positions, normals, strict=True):
        GL.glNormal3dv(normal)
        GL.glVertex3dv(position)
    GL.glEnd()


def lit_colours(gl: Mesa, positions, normals) -> np.ndarray:
    """GL's lit RGB at each position with its normal (feedback mode, GL_3D_COLOR), (K, 3).

    Fails if a point lies outside the view volume (GL returns no record for it) or if GL
    reports an alpha other than 1.
    """
    size = 8 * len(positions) + 16
    records = parse_feedback(gl.feedback(lambda: draw_points(gl, positions, normals), size), int(gl.GL.GL_POINT_TOKEN), 7)
    assert len(records) == len(positions), "every point lies inside the view volume"
    np.testing.assert_array_equal(records[:, 6], 1.0)
    return records[:, 3:6]


def last_vertex_provokes(gl: Mesa) -> bool:
    return gl.GL.glGetIntegerv(gl.GL.GL_PROVOKING_VERTEX) == gl.GL.GL_LAST_VERTEX_CONVENTION

