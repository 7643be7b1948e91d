"""The preview target: the selected objects through the scene camera, one tile per model.

    mesh & scene (bpy) → arrays → samples (screen pixels, depth-tested) → model
    → illumination → writer (a contact-sheet image, and a file when asked)

The samples come from ``shading.screen`` and are lit by the same model shaders as
texels; the tiles and extras are laid out by ``sheet.py``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..blender import files, images, paths
from ..blender import scene as read
from ..blender.lights import missing_viewer_reason, preview_camera_error
from ..errors import BakeError
from ..shading.maps import SCALE_TEXT, heat_tile, object_scales
from ..shading.models import MODEL_IDS, MODELS, add_fallback, describe_fallback
from ..shading.screen import (
    SAMPLE_COUNTS,
    Camera,
    PixelSamples,
    fit_window,
    nearest,
    rasterize,
    sample_offsets,
    view_frame,
    visible_bounds,
)
from ..surface import Inputs, NormalOptions, ObjectSurface, bake_notes, prepare_surface
from . import memory
from .base import Report, Steps, Target, describe_rays
from .sheet import EXTRAS, contact_sheet, extra_map

PREVIEW_IMAGE = "Shading Models Preview"
FRAMINGS = ("CAMERA", "FIT")


@dataclass(frozen=True)
class PreviewOptions(NormalOptions):
    models: tuple[str, ...] = MODEL_IDS
    extras: tuple[str, ...] = ()
    resolution: int = 512  # width of each tile; the height follows the render's aspect
    filepath: str = ""
    samples: int = 4  # per pixel, on a rotated grid: 1 (aliased), 4, 9 or 16
    framing: str = "CAMERA"  # CAMERA: what a render shows; FIT: cropped to the objects

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "samples", int(self.samples))  # the operator's enum gives '4'
        if self.samples not in SAMPLE_COUNTS:
            raise BakeError(f"Samples per pixel must be one of {', '.join(map(str, SAMPLE_COUNTS))}, not {self.samples}")
        if self.framing not in FRAMINGS:
            raise BakeError(f"'{self.framing}' is not a framing: one of {', '.join(FRAMINGS)}")
        object.__setattr__(self, "models", tuple(m for m in MODEL_IDS if m in self.models))
        object.__setattr__(self, "extras", tuple(e for e in EXTRAS if e in self.extras))
        if not self.models and not self.extras:
            raise BakeError("Choose at least one model or extra to show")

    @property
    def shaded(self) -> list[str]:
        """Every model a tile or an extra needs, in the registry's order."""
        needed = {*self.models, *(m for e in self.extras for m in EXTRAS[e].models)}
        return [m for m in MODEL_IDS if m in needed]


def require_camera(scene) -> None:
    """The preview looks through the scene camera: refuse one without it, saying that (and
    not, as the surfaces' check would, that a specular term needs a viewer)."""
    reason = missing_viewer_reason(scene)
    if reason is not None:
        raise BakeError(preview_camera_error(reason))


def camera(scene, depsgraph, width: int) -> Camera:
    """The scene camera as Blender projects through it (lens, sensor fit, shift, ortho scale,
    the render's resolution and pixel aspect), at ``width`` pixels and the render's aspect."""
    require_camera(scene)
    obj = scene.camera.evaluated_get(depsgraph)
    data = obj.data
    if data.type == "PANO":
        raise BakeError("Panoramic cameras are not supported by the preview: use a perspective or orthographic one")
    render = scene.render
    resolution = (render.resolution_x, render.resolution_y)
    pixel_aspect = (render.pixel_aspect_x, render.pixel_aspect_y)
    aspect = (resolution[1] * pixel_aspect[1]) / (resolution[0] * pixel_aspect[0])
    height = max(int(round(width * aspect)), 1)
    frame = view_frame(
        perspective=data.type != "ORTHO", lens=data.lens, sensor=(data.sensor_width, data.sensor_height),
        sensor_fit=data.sensor_fit, ortho_scale=data.ortho_scale, shift=(data.shift_x, data.shift_y),
        resolution=resolution, pixel_aspect=pixel_aspect,
    )
    # Blender looks through the camera's axes, not its scale (Matrix.normalized()).
    matrix = read.world_matrix(obj)
    matrix[:3, :3] /= np.linalg.norm(matrix[:3, :3], axis=0)
    return Camera(np.linalg.inv(matrix), data.type != "ORTHO", frame, width, height, data.clip_start)


@dataclass
class ObjectView:
    """One object's surface and its pixels in the camera's view."""

    prepared: ObjectSurface
    samples: PixelSamples
    visible: np.ndarray | None = None  # indices into samples, filled by the depth test


def world_triangles(prepared: ObjectSurface) -> np.ndarray:
    """(T, 3, 3) world-space corners of the object's loop triangles."""
    surface = prepared.surface
    return np.take(surface.mesh.positions, surface.mesh.corner_verts[surface.triangles], axis=0)


@dataclass(frozen=True)
class Preview:
    sheet: np.ndarray  # (H, W, 4) linear RGBA, rows from the bottom
    tiles: dict[str, np.ndarray]  # (H, W, 4): straight colour, alpha = share of the samples covered
    seconds: dict[str, float]
    size: tuple[int, int]
    image: str = ""
    filepath: str = ""
    created: str = ""  # the report line of a folder created for the file
    scales: dict[str, dict[str, float]] = field(default_factory=dict)  # extra → object → its heat map's top
    owner: np.ndarray | None = None  # (H, W) the object covering most of each pixel's samples, −1 none
    notes: tuple[str, ...] = ()  # warnings of the objects' surfaces (Base Colors not read)
    fallback: tuple[int, int, int] | None = None  # FAST_PHONG: models.Shader.fallback's counts


def framed_camera(inputs: Inputs, options: PreviewOptions, triangles: list[np.ndarray]) -> Camera:
    """The scene camera, or with ``framing`` FIT its view cropped to the objects' bounds in it."""
    cam = camera(inputs.scene, inputs.depsgraph, options.resolution)
    if options.framing == "FIT":
        bounds = visible_bounds(cam, triangles)
        if bounds is not None:
            cam = cam.window(*fit_window(bounds))
    return cam


@dataclass
class Accumulated:
    """Per model, the sum of the colours of each pixel's covered samples; per object, how many."""

    colour: dict[str, np.ndarray]  # model → (H·W, 3) float64
    coverage: np.ndarray  # (objects, H·W) samples covered per pixel


def render(inputs: Inputs, options: PreviewOptions) -> Steps:
    """Tiles for the models (and extras), composed into one labelled sheet; yields the
    fraction done after each pass of samples, returns a :class:`Preview` (nothing written).

    Each pixel is sampled ``options.samples`` times on a rotated grid; each sample is
    depth-tested and shaded on its own, and the pixel gets the mean colour of its covered
    samples with the share covered as alpha, so silhouettes are antialiased."""
    started = time.perf_counter()
    require_camera(inputs.scene)  # before the surfaces, whose check would blame a specular term
    memory.check_rays(inputs, options)
    prepared = [prepare_surface(obj, inputs, options, triangles=True) for obj in inputs.objects]
    triangles = [world_triangles(p) for p in prepared]
    cam = framed_camera(inputs, options, triangles)
    groups = len(options.outputs.groups)
    memory.check(
        memory.preview_bytes(cam.width * cam.height, len(options.shaded) * groups, len(options.extras), len(prepared)),
        f"A preview of {cam.width}×{cam.height} pixels a tile", "lower the resolution (the height follows the render's aspect)",
    )
    shaded = options.shaded
    shaders = {model: [MODELS[model].shader(p.surface) for p in prepared] for model in shaded}
    pixels = cam.width * cam.height
    width = options.outputs.width
    total = Accumulated({m: np.zeros((pixels, width)) for m in shaded}, np.zeros((len(prepared), pixels), np.int64))
    seconds = {"samples": time.perf_counter() - started, **dict.fromkeys(shaded, 0.0)}
    offsets = sample_offsets(options.samples)
    for index, (dx, dy) in enumerate(offsets):
        start = time.perf_counter()
        views = [ObjectView(p, rasterize(cam.offset(dx, dy), t)) for p, t in zip(prepared, triangles, strict=True)]
        winners, _ = nearest([v.samples for v in views])
        for k, (view, visible) in enumerate(zip(views, winners, strict=True)):
            view.visible = visible
            total.coverage[k] += np.bincount(view.samples.pixel[visible], minlength=pixels)
        seconds["samples"] += time.perf_counter() - start
        for model in shaded:
            start = time.perf_counter()
            add_colours(total.colour[model], views, shaders[model])
            seconds[model] += time.perf_counter() - start
        yield (index + 1) / len(offsets)
    start = time.perf_counter()
    split = [[model_tile(total.colour[m][:, 3 * g:3 * g + 3], total.coverage, len(offsets), cam) for g in range(groups)]
             for m in shaded]
    per_group = dict(zip(shaded, split, strict=True))
    # A model's tile for the extras: its colours added up over the groups (the chosen terms' sum).
    tiles = {m: t[0] if groups == 1 else _added(t) for m, t in per_group.items()}
    owner = owners(total.coverage).reshape(cam.height, cam.width)
    names = [p.obj.name for p in prepared]
    labels = [output.label for output in options.written]
    shown = [(f"{MODELS[m].label} · {label}" if label else MODELS[m].label, tile, None)
             for m in options.models for label, tile in zip(labels, per_group[m], strict=True)]
    scales = {}
    for extra in options.extras:
        values, alpha = extra_map(extra, tiles)
        tops = object_scales(values, alpha, owner, len(names))
        scales[EXTRAS[extra].title] = dict(zip(names, tops, strict=True))
        if len(names) > 1:  # each object against its own scale: the report lists them
            own = np.asarray(tops)[owner]
            scaled = np.divide(values, own, out=np.zeros_like(values), where=(owner >= 0) & (own > 0))
            shown.append((f"{EXTRAS[extra].title}, per object", heat_tile(scaled, alpha, 1.0), tuple(zip(names, tops, strict=True))))
        else:
            top = tops[0] if tops else 0.0
            shown.append((EXTRAS[extra].title, heat_tile(values, alpha, top), top))
    sheet = contact_sheet(shown, cam.width, cam.height)
    seconds["sheet"] = time.perf_counter() - start
    notes = bake_notes(prepared)
    if not total.coverage.any():  # e.g. every object behind the camera or outside its view
        notes += ("None of the selected objects is in the camera's view: the tiles are empty",)
    fallback = None
    for shader in (s for each in shaders.values() for s in each):
        fallback = add_fallback(fallback, shader.fallback)
    return Preview(
        sheet, tiles, seconds, (cam.width, cam.height), scales=scales, owner=owner, notes=notes, fallback=fallback
    )


def add_colours(colour: np.ndarray, views: list[ObjectView], shaders: list) -> None:
    """Add one pass's shaded visible samples of every object to ``colour`` (H·W, 3)."""
    for view, shader in zip(views, shaders, strict=True):
        if len(view.visible):
            samples = view.samples
            values = shader(samples.triangle[view.visible], samples.bary[view.visible])
            colour[samples.pixel[view.visible]] += values  # one sample per pixel per pass: no repeats


def model_tile(colour: np.ndarray, coverage: np.ndarray, samples: int, cam: Camera) -> np.ndarray:
    """(H, W, 4) linear RGBA: the mean colour of each pixel's covered samples, alpha the share
    covered (straight alpha, as the preview image stores it); uncovered pixels transparent."""
    covered = coverage.sum(axis=0)
    tile = np.zeros((len(covered), 4), np.float32)
    tile[:, :3] = colour / np.maximum(covered, 1)[:, None]
    tile[:, 3] = covered / samples
    return tile.reshape(cam.height, cam.width, 4)


def _added(tiles: list[np.ndarray]) -> np.ndarray:
    """One tile of the groups' colours added up (their alpha is the same coverage)."""
    out = tiles[0].copy()
    for tile in tiles[1:]:
        out[..., :3] += tile[..., :3]
    return out


def owners(coverage: np.ndarray) -> np.ndarray:
    """The object with the most covered samples at each pixel (the first on ties), −1 where none."""
    if not len(coverage):
        return np.full(coverage.shape[1], -1)
    return np.where(coverage.max(axis=0) > 0, coverage.argmax(axis=0), -1)


def steps(inputs: Inputs, options: PreviewOptions) -> Steps:
    """:func:`render`, then the sheet into the image 'Shading Models Preview' and the file."""
    if options.filepath:
        images.check_output(options.filepath)
    preview = yield from render(inputs, options)
    height, width = preview.sheet.shape[:2]
    plan = images.plan_image(PREVIEW_IMAGE, width, height, True, alpha_mode="PREMUL")
    sheet = preview.sheet.reshape(-1, 4).copy()
    sheet[:, :3] *= sheet[:, 3:]  # stored premultiplied: see ImagePlan.alpha_mode
    [(image, _, _)] = images.commit_images([(plan, sheet, "", "")])
    saved = created = ""
    if options.filepath:
        target = paths.absolute(options.filepath)
        created = paths.make_folder(target)
        saved = str(files.save_pixels(preview.sheet, target))
    return replace(preview, image=image.name, filepath=saved, created=created)


def reports(preview: Preview, options: PreviewOptions) -> list[Report]:
    total = sum(preview.seconds.values())
    framing = ", framed to the objects" if options.framing == "FIT" else ""
    warnings = [("WARNING", note) for note in preview.notes]
    lines = warnings + [("INFO", preview.created)] * bool(preview.created) + [(
        "INFO",
        f"Preview of {len(options.models)} model(s){describe_rays(options)} at {preview.size[0]}×{preview.size[1]}, "
        f"{options.samples} sample(s) per pixel{framing}, in {total:.2f} s "
        f"→ image '{preview.image}'" + (f", saved {preview.filepath}" if preview.filepath else ""),
    )]
    if preview.fallback:
        lines.append(("INFO", describe_fallback(*preview.fallback, options.fast_phong_tolerance)))
    for title, tops in preview.scales.items():
        if len(tops) > 1:
            each = ", ".join(f"'{name}' {top:.3g}" for name, top in tops.items())
            lines.append(("INFO", f"{title}: scaled per object, 0 to each object's {SCALE_TEXT}: {each}"))
    return lines


TARGET = Target(
    "PREVIEW", "Preview Sheet", "The selected objects through the scene camera, a tile per model, in one image",
    PreviewOptions, steps, reports,
)
