"""The preview target: the selected objects through the scene camera, one tile per model.

    mesh & scene (bpy) → arrays → samples (screen pixels, depth-tested) → model
    → illumination → writer (a contact-sheet image, and a file when asked)

The samples come from ``shading.screen`` and are lit by the same model shaders as
texels; the tiles and extras are laid out by ``sheet.py``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..blender import files, images, paths
from ..blender import scene as read
from ..blender.lights import missing_viewer_reason, preview_camera_error
from ..errors import BakeError
from ..shading.maps import heat_scale, heat_tile
from ..shading.models import MODEL_IDS, MODELS
from ..shading.screen import Camera, PixelSamples, nearest, rasterize
from ..surface import Inputs, NormalOptions, ObjectSurface, bake_notes, prepare_surface
from .base import Report, Steps, Target
from .sheet import EXTRAS, contact_sheet, extra_map

PREVIEW_IMAGE = "Shading Models Preview"


@dataclass(frozen=True)
class PreviewOptions(NormalOptions):
    models: tuple[str, ...] = MODEL_IDS
    extras: tuple[str, ...] = ()
    resolution: int = 512  # width of each tile; the height follows the render's aspect
    filepath: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "models", tuple(m for m in MODEL_IDS if m in self.models))
        object.__setattr__(self, "extras", tuple(e for e in EXTRAS if e in self.extras))
        if not self.models and not self.extras:
            raise BakeError("Choose at least one model or extra to show")

    @property
    def shaded(self) -> list[str]:
        """Every model a tile or an extra needs, in the registry's order."""
        needed = {*self.models, *(m for e in self.extras for m in EXTRAS[e].models)}
        return [m for m in MODEL_IDS if m in needed]


def camera(scene, depsgraph, width: int) -> Camera:
    """The scene camera as the projection needs it, at ``width`` pixels and the render's aspect."""
    reason = missing_viewer_reason(scene)
    if reason is not None:
        raise BakeError(preview_camera_error(reason))
    obj = scene.camera
    data = obj.data
    if data.type == "PANO":
        raise BakeError("Panoramic cameras are not supported by the preview: use a perspective or orthographic one")
    render = scene.render
    aspect = (render.resolution_y * render.pixel_aspect_y) / (render.resolution_x * render.pixel_aspect_x)
    height = max(int(round(width * aspect)), 1)
    matrix = np.linalg.inv(read.world_matrix(obj.evaluated_get(depsgraph)))
    if data.type == "ORTHO":
        scale = 1.0 / data.ortho_scale
    else:
        fit = data.sensor_fit
        sensor = data.sensor_height if fit == "VERTICAL" else data.sensor_width
        scale = data.lens / sensor
    return Camera(matrix, data.type != "ORTHO", scale, width, height, data.clip_start, (data.shift_x, data.shift_y))


@dataclass
class ObjectView:
    """One object's surface and its pixels in the camera's view."""

    prepared: ObjectSurface
    samples: PixelSamples
    visible: np.ndarray | None = None  # indices into samples, filled by the depth test


def object_view(obj, inputs: Inputs, cam: Camera, options: NormalOptions) -> ObjectView:
    prepared = prepare_surface(obj, inputs, options, triangles=True)
    surface = prepared.surface
    corners = np.take(surface.mesh.positions, surface.mesh.corner_verts[surface.triangles], axis=0)
    return ObjectView(prepared, rasterize(cam, corners))


@dataclass(frozen=True)
class Preview:
    sheet: np.ndarray  # (H, W, 4) linear RGBA, rows from the bottom
    tiles: dict[str, np.ndarray]
    seconds: dict[str, float]
    size: tuple[int, int]
    image: str = ""
    filepath: str = ""
    created: str = ""  # the report line of a folder created for the file
    notes: tuple[str, ...] = ()  # warnings of the objects' surfaces (Base Colors not read)


def render(inputs: Inputs, options: PreviewOptions) -> Steps:
    """Tiles for the models (and extras), composed into one labelled sheet; yields the
    fraction done after each model, returns a :class:`Preview` (nothing written)."""
    started = time.perf_counter()
    cam = camera(inputs.scene, inputs.depsgraph, options.resolution)
    views = [object_view(obj, inputs, cam, options) for obj in inputs.objects]
    winners, _ = nearest([v.samples for v in views])
    for view, visible in zip(views, winners, strict=True):
        view.visible = visible
    seconds = {"samples": time.perf_counter() - started}
    tiles = {}
    shaded = options.shaded
    for index, model in enumerate(shaded):
        start = time.perf_counter()
        tiles[model] = model_tile(model, views, cam)
        seconds[model] = time.perf_counter() - start
        yield (index + 1) / len(shaded)
    start = time.perf_counter()
    shown = [(MODELS[m].label, tiles[m], None) for m in options.models]
    for extra in options.extras:
        values, alpha = extra_map(extra, tiles)
        top = heat_scale(values, alpha)
        shown.append((EXTRAS[extra].title, heat_tile(values, alpha, top), top))
    sheet = contact_sheet(shown, cam.width, cam.height)
    seconds["sheet"] = time.perf_counter() - start
    notes = bake_notes([v.prepared for v in views])
    return Preview(sheet, tiles, seconds, (cam.width, cam.height), notes=notes)


def steps(inputs: Inputs, options: PreviewOptions) -> Steps:
    """:func:`render`, then the sheet into the image 'Shading Models Preview' and the file."""
    if options.filepath:
        images.check_output(options.filepath)
    preview = yield from render(inputs, options)
    height, width = preview.sheet.shape[:2]
    plan = images.plan_image(PREVIEW_IMAGE, width, height, True)
    [(image, _, _)] = images.commit_images([(plan, preview.sheet.reshape(-1, 4), "", "")])
    saved = created = ""
    if options.filepath:
        target = paths.absolute(options.filepath)
        created = paths.make_folder(target)
        saved = str(files.save_pixels(preview.sheet, target))
    return Preview(preview.sheet, preview.tiles, preview.seconds, preview.size, image.name, saved, created, preview.notes)


def model_tile(model: str, views: list[ObjectView], cam: Camera) -> np.ndarray:
    """(H, W, 4) linear RGBA of one model; uncovered pixels transparent."""
    tile = np.zeros((cam.width * cam.height, 4), np.float32)
    for view in views:
        if not len(view.visible):
            continue
        shader = MODELS[model].shader(view.prepared.surface)
        samples = view.samples
        tile[samples.pixel[view.visible], :3] = shader(samples.triangle[view.visible], samples.bary[view.visible])
        tile[samples.pixel[view.visible], 3] = 1.0
    return tile.reshape(cam.height, cam.width, 4)


def reports(preview: Preview, options: PreviewOptions) -> list[Report]:
    total = sum(preview.seconds.values())
    warnings = [("WARNING", note) for note in preview.notes]
    return warnings + [("INFO", preview.created)] * bool(preview.created) + [(
        "INFO",
        f"Preview of {len(options.models)} model(s) at {preview.size[0]}×{preview.size[1]} in {total:.2f} s "
        f"→ image '{preview.image}'" + (f", saved {preview.filepath}" if preview.filepath else ""),
    )]


TARGET = Target(
    "PREVIEW", "Preview Sheet", "The selected objects through the scene camera, a tile per model, in one image",
    PreviewOptions, steps, reports,
)
