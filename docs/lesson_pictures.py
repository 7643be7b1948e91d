"""The lesson's pictures (docs/theory.md), made from the real add-on by ``make docs``.

Each ``*_picture`` function builds one small scene, runs the add-on's operators
(``bpy.ops.shading_models.preview``, ``.bake``, ``.export_image``) and writes one PNG into
``docs/images/``. What the scenes hold (tessellations, exponents, lights, cameras) is
written here and repeated in the captions of docs/theory.md. Import this module only after
``blender_env.start_or_exit`` has imported bpy and installed the add-on (make_pictures.py
does).
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import bpy
import demo_figures
import figures
import numpy as np
import showcase
from mathutils import Vector

BACKGROUND = 0.94  # the sheets' light grey, as showcase.contact_sheet uses
ADDON = "bl_ext.user_default.shading_models"  # the installed extension's package


# --- scenes ---------------------------------------------------------------------------


def empty_scene(size: tuple[int, int]) -> bpy.types.Scene:
    """A new empty scene whose render (and so the preview's tiles) has ``size``'s aspect."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    return scene


def material(name: str, **coefficients) -> bpy.types.Material:
    """A material with the add-on's coefficients; a ``diffuse_color`` given is its Od
    (diffuse source CUSTOM: the default source, the Principled BSDF's grey Base Color,
    would ignore it)."""
    mat = bpy.data.materials.new(name)
    if "diffuse_color" in coefficients:
        coefficients.setdefault("diffuse_source", "CUSTOM")
    for key, value in coefficients.items():
        setattr(mat.shading_models, key, value)
    return mat


def sun(toward_light, color=(1.0, 1.0, 1.0), intensity: float = 1.0, name: str = "Sun"):
    """A sun whose light comes from ``toward_light`` (its +Z axis points there: L = that, normalised)."""
    data = bpy.data.lights.new(name, "SUN")
    data.color = color
    data.shading_models.intensity = intensity
    obj = bpy.data.objects.new(name, data)
    obj.rotation_euler = Vector(toward_light).normalized().to_track_quat("Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    return obj


def lamp(kind: str, location, color=(1.0, 1.0, 1.0), intensity: float = 1.0, name: str = "Lamp", aim=None):
    """A point or spot light at ``location``; a spot shines along its −Z, aimed at ``aim``."""
    data = bpy.data.lights.new(name, kind)
    data.color = color
    data.shading_models.intensity = intensity
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    if aim is not None:
        obj.rotation_euler = (Vector(aim) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    return obj


def camera(location, look_at=(0.0, 0.0, 0.0), ortho_scale: float | None = None, lens: float = 50.0):
    """The scene camera at ``location`` looking at ``look_at``: orthographic when ``ortho_scale`` is given."""
    data = bpy.data.cameras.new("Camera")
    if ortho_scale is not None:
        data.type = "ORTHO"
        data.ortho_scale = ortho_scale
    else:
        data.lens = lens
    obj = bpy.data.objects.new("Camera", data)
    obj.location = location
    obj.rotation_euler = (Vector(look_at) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def uv_sphere(segments: int, rings: int, location=(0.0, 0.0, 0.0), mat=None):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=1.0, location=location)
    obj = bpy.context.object
    bpy.ops.object.shade_smooth()
    if mat is not None:
        obj.data.materials.append(mat)
    return obj


def preview(path: Path, objects, resolution: int, models=(), extras=(), normal_source: str = "FACE_AVERAGE",
            **options) -> Path:
    """The preview operator's sheet of ``objects`` through the scene camera, saved to ``path``."""
    showcase.select_only(objects)
    bpy.context.view_layer.update()
    result = bpy.ops.shading_models.preview(
        resolution=resolution, models=set(models), extras=set(extras), normal_source=normal_source, filepath=str(path),
        **options,
    )
    if result != {"FINISHED"}:
        raise RuntimeError(f"preview of {[o.name for o in objects]} returned {result}")
    return path


def bake_image(obj, model: str, name: str, width: int, height: int, margin: int = 0) -> np.ndarray:
    """Bake ``model`` into the float image ``name`` (width × height) of ``obj``; its (H, W, 4)
    linear pixels, bottom row first, as Blender stores them."""
    showcase.select_only([obj])
    result = bpy.ops.shading_models.bake(
        model=model, target="IMAGE", name=name, resolution=64, width=width, height=height, margin=margin,
        float_image=True,
    )
    if result != {"FINISHED"}:
        raise RuntimeError(f"image bake {model} of {obj.name} returned {result}")
    image = bpy.data.images[name]
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(height, width, 4)


# --- pixels ---------------------------------------------------------------------------


def read_rgba(oiio, path: Path) -> np.ndarray:
    """(H, W, 4) float pixels of a file, top row first; opaque when the file has no alpha."""
    pixels = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)
    if pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,), np.float32)], axis=2)
    return pixels


def write_rgb(oiio, pixels: np.ndarray, path: Path, alpha: bool = False) -> Path:
    """(H, W, 3|4) values in 0–1, top row first, to an 8-bit PNG (as they are: no encoding)."""
    pixels = np.ascontiguousarray(np.clip(pixels, 0.0, 1.0), np.float32)
    if alpha and pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,), np.float32)], axis=2)
    height, width, channels = pixels.shape
    out = oiio.ImageBuf(oiio.ImageSpec(width, height, channels, oiio.UINT8))
    out.set_pixels(oiio.ROI(0, width, 0, height, 0, 1, 0, channels), pixels)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not out.write(str(path)):
        raise RuntimeError(f"writing {path} failed: {out.geterror()}")
    return path


def over_background(rgba: np.ndarray, grey: float = BACKGROUND) -> np.ndarray:
    rgb, alpha = rgba[..., :3], rgba[..., 3:4]
    return rgb * alpha + grey * (1.0 - alpha)


def ink(canvas: np.ndarray, coverage: np.ndarray | None, x: int, y: int, color=(0.15, 0.15, 0.15)) -> None:
    """Blend ``color`` into ``canvas`` (H, W, 3, top row first) where ``coverage`` (top row first) covers, at (x, y)."""
    if coverage is None:
        return
    height, width = coverage.shape
    region = canvas[y:y + height, x:x + width]
    cover = coverage[: region.shape[0], : region.shape[1], None]
    region[:] = region * (1.0 - cover) + np.asarray(color, np.float32) * cover


def text(oiio, words: str, width: int, height: int, size: int) -> np.ndarray | None:
    return showcase.text_alpha(oiio, words, width, height, size)


def label_strip(oiio, labels: list[tuple[str, float]], width: int, height: int = 40, size: int = 22) -> np.ndarray:
    """A strip of ``width`` with each label centred at its fraction of the width."""
    strip = np.full((height, width, 3), BACKGROUND, np.float32)
    box = 360
    for words, fraction in labels:
        left = int(round(fraction * width)) - box // 2
        coverage = text(oiio, words, box, height, size)
        if coverage is None:
            continue
        lo, hi = max(left, 0), min(left + box, width)
        ink(strip[:, lo:hi], coverage[:, lo - left:hi - left], 0, 0)
    return strip


# --- a line plot, drawn with numpy ---------------------------------------------------------


def draw_curve(canvas: np.ndarray, xs: np.ndarray, ys: np.ndarray, color, radius: float = 1.4) -> None:
    """An antialiased polyline through pixel coordinates (xs, ys), rows from the top."""
    steps = max(int(np.hypot(np.diff(xs), np.diff(ys)).sum() * 3), 2)
    t = np.linspace(0.0, len(xs) - 1.0, steps)
    px, py = np.interp(t, np.arange(len(xs)), xs), np.interp(t, np.arange(len(ys)), ys)
    cover = np.zeros(canvas.shape[:2], np.float32)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            cx, cy = np.floor(px).astype(int) + dx, np.floor(py).astype(int) + dy
            distance = np.hypot(cx + 0.5 - px, cy + 0.5 - py)
            value = np.clip(radius + 0.5 - distance, 0.0, 1.0).astype(np.float32)
            inside = (cx >= 0) & (cx < canvas.shape[1]) & (cy >= 0) & (cy < canvas.shape[0])
            np.maximum.at(cover, (cy[inside], cx[inside]), value[inside])
    canvas[:] = canvas * (1.0 - cover[..., None]) + np.asarray(color, np.float32) * cover[..., None]


def plot_panel(oiio, series, x_edges, size, title: str, y_label: str, y_range) -> np.ndarray:
    """One panel: curves ``series`` [(xs 0–1, ys, colour, name)], dotted verticals at
    ``x_edges``, a title and a legend. (H, W, 3), top row first."""
    width, height = size
    left, right, top, bottom = 70, 20, 44, 16
    canvas = np.full((height, width, 3), 1.0, np.float32)
    plot_w, plot_h = width - left - right, height - top - bottom
    lo, hi = y_range

    def to_px(x, y):
        return left + np.asarray(x) * plot_w, top + (1.0 - (np.asarray(y) - lo) / (hi - lo)) * plot_h

    for edge in x_edges:  # the mesh's edges: dotted
        column = int(round(left + edge * plot_w))
        canvas[top:top + plot_h:6, column:column + 1] = 0.6
        canvas[top + 1:top + plot_h:6, column:column + 1] = 0.6
    if lo < 0.0 < hi:
        zero = int(round(to_px(0.0, 0.0)[1]))
        canvas[zero, left:left + plot_w] = 0.75
    canvas[top:top + plot_h, left] = canvas[top:top + plot_h, left + plot_w - 1] = 0.3
    canvas[top, left:left + plot_w] = canvas[top + plot_h - 1, left:left + plot_w] = 0.3
    for xs, ys, color, _ in series:
        draw_curve(canvas, *to_px(xs, ys), color)
    ink(canvas, text(oiio, title, width, 30, 20), 0, 6)
    for value in (lo, hi):
        mark = f"{value:g}"
        y = int(to_px(0.0, value)[1]) - 10
        ink(canvas, text(oiio, mark, left - 8, 20, 14), 0, max(y, 0))
    ink(canvas, text(oiio, y_label, left - 4, 20, 14), 0, top + plot_h // 2 - 10)
    x = left + 12
    for _, _, color, name in series:  # the legend, inside the panel's top left
        canvas[top + 14:top + 17, x:x + 24] = color
        coverage = text(oiio, name, 130, 22, 15)
        if coverage is not None:
            coverage = coverage.copy()
            coverage[:, :12] = 0.0  # the label is centred in its box: keep clear of the swatch
        ink(canvas, coverage, x + 8, top + 4)
        x += 150
    return canvas


# --- the pictures ---------------------------------------------------------------------------


def four_models_picture(oiio, out: Path) -> Path:
    """One coarse UV sphere (16 × 8) under a point light, through a perspective camera:
    the four models, |Phong − Gouraud| and |fast Phong − Phong| (the preview's extras).
    Fast Phong is Bishop & Weimer's method alone (no fallback to exact Phong), whose error
    is the lesson here."""
    empty_scene((400, 400))
    shiny = material("Clay", ka=0.15, kd=0.7, ks=0.6, shininess=30, diffuse_color=(0.75, 0.35, 0.2))
    sphere = uv_sphere(16, 8, mat=shiny)
    sphere.rotation_euler = (0.0, 0.0, 0.2)
    lamp("POINT", (2.5, -3.0, 3.5), intensity=1.1)
    camera((0.0, -5.2, 1.4), lens=80)
    options = {"extras": ("DIFFERENCE", "FAST_PHONG_ERROR"), "fast_phong_tolerance": 1e6}
    path = preview(out, [sphere], 260, models=("FLAT", "GOURAUD", "PHONG", "FAST_PHONG"), **options)
    scales = demo_figures.preview_results([sphere], resolution=260, **options).scales
    figures.write("fast-phong.md", "four-models-fast-phong-top", f"{scales['|Fast Phong − Phong|'][sphere.name]:.3g}")
    return path


# Gouraud's highlights: a sun and an orthographic camera, so the highlight's centre (where
# N = H) is one direction in space; the sphere is turned so that a face's centre, or a vertex,
# lies exactly there.
HIGHLIGHT_L = Vector((0.55, -0.75, 0.65)).normalized()
HIGHLIGHT_V = Vector((0.0, -1.0, 0.25)).normalized()


def _turned_sphere(segments: int, rings: int, at: str, mat) -> bpy.types.Object:
    """A UV sphere turned so that a quad's centre (``at="face"``) or a vertex (``"vertex"``)
    of its ring just above the equator points along H."""
    sphere = uv_sphere(segments, rings, mat=mat)
    mesh = sphere.data
    halfway = (HIGHLIGHT_L + HIGHLIGHT_V).normalized()
    if at == "vertex":  # the frontmost vertex of the ring just above the equator
        ring = min(v.co.z for v in mesh.vertices if v.co.z > 1e-3)
        point = min((v.co.copy() for v in mesh.vertices if abs(v.co.z - ring) < 1e-4), key=lambda p: p.y)
    else:  # the frontmost quad just above the equator
        ring = min(p.center.z for p in mesh.polygons if p.center.z > 1e-3)
        point = min((p.center.copy() for p in mesh.polygons if abs(p.center.z - ring) < 1e-4), key=lambda c: c.y)
    sphere.rotation_mode = "QUATERNION"
    sphere.rotation_quaternion = point.normalized().rotation_difference(halfway)
    return sphere


def gouraud_highlights_picture(oiio, work: Path, out: Path) -> Path:
    """Gouraud, Phong and |Phong − Gouraud| on a UV sphere of 12 × 6 with the highlight's
    centre on a face's centre, then on a vertex (the same sphere turned a little), then on
    a 48 × 24 sphere."""
    rows = []
    cases = [
        ((12, 6), "face", "12 × 6 sphere: the highlight's centre falls inside a face"),
        ((12, 6), "vertex", "the same sphere turned: the centre falls on a vertex"),
        ((48, 24), "face", "48 × 24 sphere: the centre inside a face again"),
    ]
    for index, ((segments, rings), at, _) in enumerate(cases):
        empty_scene((400, 400))
        shiny = material("Glaze", ka=0.12, kd=0.6, ks=0.7, shininess=60, diffuse_color=(0.2, 0.35, 0.7))
        sphere = _turned_sphere(segments, rings, at, shiny)
        sun(HIGHLIGHT_L)
        camera(HIGHLIGHT_V * 8.0, ortho_scale=2.5)
        rows.append(preview(work / f"highlights_{index}.png", [sphere], 220, models=("GOURAUD", "PHONG"),
                            extras=("DIFFERENCE",)))
    return showcase.contact_sheet(oiio, rows, out, columns=1, labels=[c[2] for c in cases])


# Mach bands: an open cylinder of twelve faces (30° each), grey, lit by one sun, seen
# orthographically from the front, where it shows four faces and a little more. Its UVs
# run around it (u = angle / 360°), so an image bake of a few texel rows reads the
# intensity along the surface. A closed ring gives every vertex two faces, so every vertex
# normal is the cylinder's own normal there.
RING_SEGMENTS = 12
SHOWN = math.radians(60.0)  # the profile is plotted for angles −60° … 60° (0 faces the camera)


def ring_mesh(mat, segments: int, start: float, height: float, smooth: bool = False) -> bpy.types.Object:
    """An open cylinder of radius 1 around the z axis: ``segments`` flat faces, vertex k at
    the angle a = start + k·360°/segments (x = cos a, y = sin a), ``height`` tall, face k's
    UVs from u = k/segments to (k + 1)/segments, so a row of texels runs around it."""
    angles = [math.radians(start) + 2 * math.pi * i / segments for i in range(segments)]
    points = [(math.cos(a), math.sin(a), z) for a in angles for z in (-height / 2, height / 2)]
    faces = [(2 * i, 2 * ((i + 1) % segments), 2 * ((i + 1) % segments) + 1, 2 * i + 1) for i in range(segments)]
    mesh = bpy.data.meshes.new("Ring")
    mesh.from_pydata(points, [], faces)
    if smooth:
        mesh.shade_smooth()
    uv = mesh.uv_layers.new(name="UVMap")
    for polygon in mesh.polygons:
        for corner, u, v in zip(polygon.loop_indices, (0, 1, 1, 0), (0, 0, 1, 1), strict=True):
            uv.data[corner].uv = ((polygon.index + u) / segments, v)
    mesh.materials.append(mat)
    obj = bpy.data.objects.new("Ring", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def ring_cylinder(mat) -> bpy.types.Object:
    """The Mach-band cylinder (height 1.2) of RING_SEGMENTS flat faces; vertex k at the angle
    φ = −90° + k·30° from the −Y axis (x = sin φ, y = −cos φ: a = φ − 90°); u = (φ + 90°)/360°."""
    return ring_mesh(mat, RING_SEGMENTS, -180.0, 1.2)


def _mach_scene():
    empty_scene((400, 320))
    grey = material("Grey", ka=0.1, kd=0.85, ks=0.0, diffuse_color=(0.8, 0.8, 0.8))
    ring = ring_cylinder(grey)
    azimuth, elevation = math.radians(-15.0), math.radians(20.0)
    sun((math.sin(azimuth) * math.cos(elevation), -math.cos(azimuth) * math.cos(elevation), math.sin(elevation)))
    camera((0.0, -6.0, 0.0), ortho_scale=1.9)
    bpy.context.view_layer.update()
    return ring


def mach_bands_picture(oiio, out: Path) -> Path:
    """Gouraud, Phong and the Mach-band map (|∇²I| of Gouraud) of the cylinder's front."""
    ring = _mach_scene()
    return preview(out, [ring], 300, models=("GOURAUD", "PHONG"), extras=("MACH_BANDS",))


def mach_profile_picture(oiio, out: Path) -> Path:
    """The intensity around the cylinder (a 1440 × 4 image bake, one texel row) for Gouraud
    and Phong from −60° to 60°, and its slope: Gouraud's is a staircase, Phong's is continuous."""
    ring = _mach_scene()
    width = 1440
    rows = {model: bake_image(ring, model, f"Profile {model}", width, 4)[2, :, 0] for model in ("GOURAUD", "PHONG")}
    angle = -math.pi / 2 + 2 * math.pi * (np.arange(width) + 0.5) / width  # φ of each texel centre
    shown = np.abs(angle) <= SHOWN
    x = (angle[shown] + SHOWN) / (2 * SHOWN)  # 0–1 across the plot
    colours = {"GOURAUD": (0.85, 0.4, 0.1), "PHONG": (0.15, 0.35, 0.8)}
    names = {"GOURAUD": "Gouraud", "PHONG": "Phong"}
    step = 2 * math.pi / RING_SEGMENTS
    edges = [(e + SHOWN) / (2 * SHOWN) for e in np.arange(-SHOWN + step, SHOWN - step / 2, step)]
    intensity = plot_panel(
        oiio, [(x, rows[m][shown], colours[m], names[m]) for m in rows], edges, (900, 250),
        "intensity I around the cylinder (red channel of the image bake)", "I", (0.0, 1.0),
    )
    slopes = {m: np.gradient(rows[m], angle)[shown] for m in rows}  # per radian, from neighbouring texels
    slope = plot_panel(
        oiio, [(x, slopes[m], colours[m], names[m]) for m in rows], edges, (900, 250),
        "its slope dI/dφ: a step at every edge for Gouraud, none for Phong", "dI/dφ", (-1.0, 1.0),
    )
    caption = np.full((34, 900, 3), 1.0, np.float32)
    words = "φ: angle around the cylinder, −60° (left) to 60° (right), 0° facing the camera; dotted lines: edges"
    ink(caption, text(oiio, words, 900, 30, 15), 0, 2)
    return write_rgb(oiio, np.concatenate([intensity, slope, caption]), out)


def sphere_row(oiio, out: Path, materials: list, labels: list[str], width: int = 900, spacing: float = 2.4,
               light=(-0.55, -1.0, 0.6)) -> Path:
    """Smooth spheres (64 × 32) side by side, one per material, under one white sun
    (``light``: toward it) and an orthographic camera, shaded per pixel (the PHONG model's
    preview tile), each labelled below. The preview's own title ("Phong", centred over the
    whole row) is cut off: it would name the shading model over whichever sphere is in the
    middle, whatever the labels say."""
    count = len(materials)
    scale = spacing * count
    render = bpy.context.scene.render  # the caller's scene (materials, ambient light), at this row's aspect
    render.resolution_x, render.resolution_y = width, int(round(width / count))
    spheres = [uv_sphere(64, 32, location=((index - (count - 1) / 2) * spacing, 0.0, 0.0), mat=mat)
               for index, mat in enumerate(materials)]
    sun(light)
    camera((0.0, -8.0, 0.0), ortho_scale=scale)
    tile = over_background(preview_tile(oiio, out, spheres, width))
    centres = [(0.5 + (index - (count - 1) / 2) * spacing / scale) for index in range(count)]
    strip = label_strip(oiio, list(zip(labels, centres, strict=True)), tile.shape[1])
    return write_rgb(oiio, np.concatenate([tile, strip]), out)


def preview_tile(oiio, path: Path, objects, width: int, model: str = "PHONG", **options) -> np.ndarray:
    """The preview's one tile of ``model`` (H, W, 4), without the sheet's title strip and
    the colour-bar column: straight colour as the file holds it, top row first; ``options``:
    the preview operator's others (``shadows=True``, …)."""
    sheet = read_rgba(oiio, preview(path, objects, width, models=(model,), **options))
    scene = bpy.context.scene
    height = max(int(round(width * scene.render.resolution_y / scene.render.resolution_x)), 1)
    return sheet[SHEET_LABEL:SHEET_LABEL + height, :width]


SHEET_LABEL = 36  # pixels: the preview sheet's title strip above each tile (targets/sheet.py LABEL)


def phong_blinn_picture(oiio, out: Path) -> Path:
    """Three smooth spheres (64 × 32), one sun, an orthographic camera, shaded per pixel
    (the PHONG model): specular Phong n = 20, Blinn n = 80, Blinn n = 20."""
    cases = [("PHONG", 20.0, "Phong (R·V)^20"), ("BLINN", 80.0, "Blinn (N·H)^80"), ("BLINN", 20.0, "Blinn (N·H)^20")]
    empty_scene((900, 300))
    materials = [material(f"{model} {shininess:g}", ka=0.1, kd=0.55, ks=0.7, shininess=shininess,
                          diffuse_color=(0.25, 0.5, 0.3), specular_model=model) for model, shininess, _ in cases]
    return sphere_row(oiio, out, materials, [c[2] for c in cases])


# The lesson's example material (docs/theory.md, "A worked example"), lit here by one white
# sun of Il = 1 (the example's f_att·Il) under an ambient light Ia = 0.5.
EXAMPLE = {"ka": 0.2, "kd": 0.6, "ks": 0.4, "shininess": 10.0}
EXAMPLE_OD = (0.8, 0.4, 0.2)
AMBIENT = 0.5


def example_material(name: str, **changes) -> bpy.types.Material:
    values = {**EXAMPLE, **changes}
    return material(name, diffuse_color=EXAMPLE_OD, specular_color=(1.0, 1.0, 1.0), specular_model="PHONG", **values)


def _example_ambient() -> None:
    settings = bpy.context.scene.shading_models
    settings.ambient_color = (1.0, 1.0, 1.0)
    settings.ambient_intensity = AMBIENT


def terms_picture(oiio, out: Path) -> Path:
    """The example material's three terms alone (the other coefficients at 0) and their sum."""
    cases = [
        ("ambient  ka·Od·Ia", {"kd": 0.0, "ks": 0.0}),
        ("diffuse  kd·Od·Il·(N·L)", {"ka": 0.0, "ks": 0.0}),
        ("specular  ks·Os·Il·(R·V)^n", {"ka": 0.0, "kd": 0.0}),
        ("their sum  I", {}),
    ]
    empty_scene((1000, 250))
    _example_ambient()
    materials = [example_material(f"Term {index}", **changes) for index, (_, changes) in enumerate(cases)]
    return sphere_row(oiio, out, materials, [c[0] for c in cases], width=1000)


SWEEPS = {  # coefficient → its values; the others stay at the example's
    "ka": (0.0, 0.1, 0.2, 0.4, 0.8),
    "kd": (0.0, 0.2, 0.4, 0.6, 0.9),
    "ks": (0.0, 0.2, 0.4, 0.6, 0.9),
    "shininess": (1.0, 3.0, 10.0, 30.0, 100.0),
}


def sweep_picture(oiio, out: Path, coefficient: str) -> Path:
    """Five spheres of the example material, ``coefficient`` at each of SWEEPS' values."""
    values = SWEEPS[coefficient]
    symbol = "n" if coefficient == "shininess" else coefficient
    empty_scene((1000, 200))
    _example_ambient()
    materials = [example_material(f"{symbol} {value:g}", **{coefficient: value}) for value in values]
    labels = [f"{symbol} = {value:g}" + (" (example)" if value == EXAMPLE[coefficient] else "") for value in values]
    return sphere_row(oiio, out, materials, labels, width=1000)


def flat_validity_picture(oiio, work: Path, out: Path) -> Path:
    """A faceted icosahedron (the mesh's own face normals): FLAT and PHONG under a sun with
    an orthographic camera, then under a near point light with a near perspective camera."""
    rows = []
    cases = [
        ("far light, far viewer: flat = Phong", True),
        ("near light, near viewer: flat ≠ Phong", False),
    ]
    for index, (_, far) in enumerate(cases):
        empty_scene((400, 400))
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, radius=1.0)
        gem = bpy.context.object
        bpy.ops.object.shade_flat()
        gem.rotation_euler = (0.3, 0.2, 0.4)
        gem.data.materials.append(material("Gem", ka=0.12, kd=0.65, ks=0.5, shininess=12,
                                           diffuse_color=(0.55, 0.7, 0.25)))
        if far:
            sun((0.6, -0.9, 0.8))
            camera((2.0, -7.0, 3.0), ortho_scale=2.6)
        else:
            lamp("POINT", (1.2, -1.5, 1.6), intensity=1.3)
            camera((0.9, -2.6, 1.1), lens=32)
        rows.append(preview(work / f"flat_{index}.png", [gem], 260, models=("FLAT", "PHONG"), normal_source="MESH"))
    return showcase.contact_sheet(oiio, rows, out, columns=1, labels=[c[0] for c in cases])


def rgb_cmyk_picture(oiio, work: Path, out: Path) -> Path:
    """Three spot lights, red, green and blue, on a white plane (PHONG image bake, 240²),
    then the add-on's separated CMYK TIFF of it: each ink on white paper, and all four."""
    empty_scene((400, 400))
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.object
    plane.data.materials.append(material("Paper", ka=0.0, kd=1.0, ks=0.0, diffuse_color=(1.0, 1.0, 1.0)))
    for index, color in enumerate(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))):
        angle = math.radians(90.0 + 120.0 * index)
        spot_at = (0.3 * math.cos(angle), 0.3 * math.sin(angle), 0.0)
        light = lamp("SPOT", (spot_at[0], spot_at[1], 4.0), color=color, intensity=1.0, name=f"Spot {index}",
                     aim=spot_at)
        light.data.spot_size = 2.0 * math.atan(0.5 / 4.0)
        light.data.spot_blend = 0.15
    camera((0.0, 0.0, 6.0), ortho_scale=2.0)
    size = 240
    linear = bake_image(plane, "PHONG", "RGB light", size, size)
    rgb_path, cmyk_path = work / "rgb_light.png", work / "rgb_light_cmyk.tif"
    for path, export_format in ((rgb_path, "PNG"), (cmyk_path, "TIFF_CMYK")):
        result = bpy.ops.shading_models.export_image(image="RGB light", filepath=str(path), format=export_format)
        if result != {"FINISHED"}:
            raise RuntimeError(f"export {export_format} returned {result}")
    rgb = read_rgba(oiio, rgb_path)[..., :3]
    inks = _raw_inks(oiio, cmyk_path)
    paper = np.ones_like(rgb)
    tiles = {
        "RGB: lights add": rgb,
        "cyan ink (C)": paper * (1.0 - inks[..., 0:1] * np.array([1.0, 0.0, 0.0])),
        "magenta ink (M)": paper * (1.0 - inks[..., 1:2] * np.array([0.0, 1.0, 0.0])),
        "yellow ink (Y)": paper * (1.0 - inks[..., 2:3] * np.array([0.0, 0.0, 1.0])),
        "black ink (K)": paper * (1.0 - inks[..., 3:4]),
        "all four inks": (1.0 - inks[..., :3]) * (1.0 - inks[..., 3:4]),
    }
    paths = [write_rgb(oiio, pixels, work / f"ink_{index}.png", alpha=True) for index, pixels in enumerate(tiles.values())]
    middle = size // 2  # the texel whose corner is the plane's centre, where the three cones overlap
    centre, shown, inked = linear[middle, middle, :3], rgb[size - 1 - middle, middle], inks[size - 1 - middle, middle]
    figures.write("theory.md", "rgb-white", (
        f"linear ({', '.join(f'{c:.3f}' for c in centre)}), shown in 8 bits as "
        f"({', '.join(str(round(255 * c)) for c in shown)}), printed with {round(100 * inked[:3].max())} % C, M "
        f"and Y and {round(100 * inked[3])} % K"))
    return showcase.contact_sheet(oiio, paths, out, columns=len(paths), labels=list(tiles), gap=10)


def _raw_inks(oiio, path: Path) -> np.ndarray:
    """(H, W, 4) C, M, Y, K in 0–1 of a CMYK TIFF, read as stored (``oiio:RawColor``), top row first."""
    settings = oiio.ImageSpec()
    settings.attribute("oiio:RawColor", 1)
    image = oiio.ImageInput.open(str(path), settings)
    if image is None:
        raise RuntimeError(f"cannot read {path}: {oiio.geterror()}")
    try:
        spec = image.spec()
        if spec.nchannels != 4:
            raise RuntimeError(f"{path} has {spec.nchannels} channels, not the four inks")
        data = np.asarray(image.read_image(oiio.FLOAT)).reshape(spec.height, spec.width, 4)
    finally:
        image.close()
    return data


# N, L, R, V and H at one point: a smooth ring (a cylinder of many faces around the z axis)
# cut by the plane z = 0, where the light and the viewer lie too, so every vector of the
# notes' diagram lies in the picture's plane. The ring is baked with PHONG into a 1-row
# image (u = θ/360°), and its cross-section drawn in that colour.
VECTOR_SEGMENTS = 192
VECTOR_L, VECTOR_V, VECTOR_P = 125.0, 50.0, 75.0  # degrees in the plane: toward the light, the viewer; the point


def _unit(degrees: float) -> np.ndarray:
    return np.array([math.cos(math.radians(degrees)), math.sin(math.radians(degrees)), 0.0])


def vectors_at_point() -> dict[str, np.ndarray]:
    """N, L, V at the point P (θ = VECTOR_P on the unit circle) and R = 2(N·L)N − L, H = normalize(L + V)."""
    normal, light, view = _unit(VECTOR_P), _unit(VECTOR_L), _unit(VECTOR_V)
    mirror = 2.0 * normal.dot(light) * normal - light
    half = (light + view) / np.linalg.norm(light + view)
    return {"N": normal, "L": light, "R": mirror, "V": view, "H": half}


def draw_arrow(canvas: np.ndarray, start, end, color, radius: float = 1.6) -> None:
    """A line from ``start`` to ``end`` (pixels, rows from the top) with a head at ``end``."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    draw_curve(canvas, np.array([start[0], end[0]]), np.array([start[1], end[1]]), color, radius)
    direction = (end - start) / np.linalg.norm(end - start)
    for turn in (2.6, -2.6):  # two barbs, about 30° off the shaft
        c, s = math.cos(turn), math.sin(turn)
        barb = end + 16.0 * np.array([c * direction[0] - s * direction[1], s * direction[0] + c * direction[1]])
        draw_curve(canvas, np.array([end[0], barb[0]]), np.array([end[1], barb[1]]), color, radius)


def vectors_picture(oiio, out: Path) -> Path:
    """The notes' diagram drawn on the add-on's bake: a cross-section of a smooth ring in the
    plane of L and V, coloured by its PHONG image bake (the example material, a sun along L,
    an orthographic camera along V), and at P the unit vectors N, L, R, V and H."""
    empty_scene((400, 400))
    _example_ambient()
    ring = ring_mesh(example_material("Example"), VECTOR_SEGMENTS, 0.0, 0.4, smooth=True)
    sun(tuple(_unit(VECTOR_L)))
    camera(tuple(8.0 * _unit(VECTOR_V)), look_at=(0.0, 0.0, 0.0), ortho_scale=3.0)
    bpy.context.view_layer.update()
    width = 4 * VECTOR_SEGMENTS
    row = bake_image(ring, "PHONG", "Ring Phong", width, 2)[0, :, :3]  # texel k: θ = (k + ½)·360°/width
    encode = importlib.import_module(f"{ADDON}.addon.shading.color").srgb_encode
    colours = np.clip(encode(np.clip(row, 0.0, None)), 0.0, 1.0)
    size, scale = 640, 170.0  # pixels; pixels per unit
    centre = np.array([size / 2, size / 2 + 110])

    def px(point) -> np.ndarray:  # the plane's (x, y) to pixels, y up
        return centre + scale * np.array([point[0], -point[1]])

    canvas = np.full((size, size, 3), 1.0, np.float32)
    # The ring's wall, seen edge-on: a band 16 px thick, each pixel the texel at its angle.
    ys, xs = np.mgrid[0:size, 0:size] + 0.5
    dx, dy = (xs - centre[0]) / scale, (centre[1] - ys) / scale
    band = np.abs(np.hypot(dx, dy) - 1.0) < 8.0 / scale
    texel = (np.arctan2(dy, dx) % (2 * np.pi)) / (2 * np.pi) * width
    canvas[band] = colours[np.minimum(texel[band].astype(int), width - 1)]
    vectors = vectors_at_point()
    point = px(vectors["N"])  # P lies on the unit circle along its own normal
    colour = {"N": (0.1, 0.1, 0.1), "L": (0.85, 0.55, 0.0), "R": (0.75, 0.2, 0.2), "V": (0.15, 0.35, 0.8),
              "H": (0.2, 0.6, 0.3)}
    length = 1.2
    for name, vector in vectors.items():
        tip = px(vectors["N"] + length * vector)
        draw_arrow(canvas, point, tip, colour[name])
        beyond = tip + 22.0 * (tip - point) / np.linalg.norm(tip - point)
        ink(canvas, text(oiio, name, 40, 30, 24), int(beyond[0]) - 20, int(beyond[1]) - 15, colour[name])
    ink(canvas, text(oiio, "P", 40, 30, 22), int(point[0]) + 2, int(point[1]) + 12)
    angles = _vector_angles(vectors)
    words = (f"N·L = {angles['NL']:.3f}   R·V = cos α = {angles['RV']:.3f}   N·H = cos β = {angles['NH']:.3f}"
             f"   α = {angles['alpha']:.0f}°, β = {angles['beta']:.0f}°")
    ink(canvas, text(oiio, words, size, 30, 17), 0, size - 40)
    return write_rgb(oiio, canvas, out)


def _vector_angles(vectors: dict[str, np.ndarray]) -> dict[str, float]:
    n, l_, r, v, h = (vectors[k] for k in "NLRVH")
    rv, nh = float(r.dot(v)), float(n.dot(h))
    return {"NL": float(n.dot(l_)), "RV": rv, "NH": nh, "alpha": math.degrees(math.acos(rv)),
            "beta": math.degrees(math.acos(nh))}


# --- shadows and ambient occlusion ---------------------------------------------------------------


def option_tiles(oiio, out: Path, objects, width: int, cases: list[tuple[str, str, dict]]) -> Path:
    """One preview tile per case ``(label, model, options)`` of the same scene, side by side
    over the sheet's grey, each labelled below."""
    tiles = [over_background(preview_tile(oiio, out, objects, width, model, **options)) for _, model, options in cases]
    row = np.concatenate(tiles, axis=1)
    labels = [(label, (index + 0.5) / len(cases)) for index, (label, _, _) in enumerate(cases)]
    return write_rgb(oiio, np.concatenate([row, label_strip(oiio, labels, row.shape[1])]), out)


def _shadow_scene():
    """A floor of 24 × 24 quads, a sphere (32 × 16) resting on it and a box beside it, white
    (ka 0.3, kd 0.7, ks 0), under a sun low from the left (Il = 1) and an ambient light
    Ia = 1, through an orthographic camera from above and in front."""
    empty_scene((400, 300))
    clay = material("Clay", ka=0.3, kd=0.7, ks=0.0, diffuse_color=(0.9, 0.9, 0.9))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=24, y_subdivisions=24, size=6.0)
    floor = bpy.context.object
    floor.data.materials.append(clay)
    ball = uv_sphere(32, 16, location=(-0.6, 0.2, 1.0), mat=clay)
    bpy.ops.mesh.primitive_cube_add(size=1.2, location=(1.3, -0.4, 0.6))
    box = bpy.context.object
    box.rotation_euler = (0.0, 0.0, 0.5)
    box.data.materials.append(clay)
    sun((-1.0, -0.45, 0.7))
    camera((0.0, -7.0, 6.0), ortho_scale=6.5)
    return [floor, ball, box]


def shadows_picture(oiio, out: Path) -> Path:
    """The scene of :func:`_shadow_scene` without shadows, with them (``V_l``) shaded per
    pixel (PHONG), and with them at the vertices only (GOURAUD: the floor's vertices are
    a quarter of a unit apart, and each face interpolates its corners' V_l)."""
    objects = _shadow_scene()
    return option_tiles(oiio, out, objects, 400, [
        ("no shadows", "PHONG", {}), ("shadows, per pixel", "PHONG", {"shadows": True}),
        ("shadows at the vertices", "GOURAUD", {"shadows": True}),
    ])


def occlusion_picture(oiio, out: Path) -> Path:
    """The scene of :func:`_shadow_scene`, ambient light only: the ambient term alone, the
    ambient term times A (Ambient Occlusion, 64 rays within 1.5), and A itself (the
    Occlusion term), per pixel (PHONG)."""
    objects = _shadow_scene()
    occlusion = {"ao_samples": 64, "ao_distance": 1.5}
    return option_tiles(oiio, out, objects, 400, [
        ("ambient  ka·Od·Ia", "PHONG", {"terms": {"AMBIENT"}}),
        ("ka·Od·Ia·A", "PHONG", {"terms": {"AMBIENT"}, "ambient_occlusion": True, **occlusion}),
        ("A  (the Occlusion term)", "PHONG", {"terms": {"OCCLUSION"}, **occlusion}),
    ])
