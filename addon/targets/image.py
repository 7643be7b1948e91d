"""The image-texture target:

    mesh & scene (bpy) → arrays → samples (UV texels) → model → illumination
    → writer (image datablock, and a file when asked)

Each texel centre inside a UV triangle is one sample (``shading.raster``); the model's
shader lights it; uncovered texels get the margin, then the image is written in one
``foreach_set``, and saved when a file is asked for. Nothing is written unless every
object of the image baked without error.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..blender import images, paths, write
from ..errors import BakeError
from ..shading.margin import extend_margin
from ..shading.models import MODELS
from ..shading.raster import CANDIDATES, UVRaster
from ..surface import BakeOptions, Inputs, Stopwatch, check_viewer, prepare_surface
from .base import Report, Steps, Target, Timed, plural, scaled

MIN_SIZE, MAX_SIZE = 1, 16384
# Working memory a bake may plan for; above it the bake refuses before allocating.
MEMORY_LIMIT = 8 << 30
# Bytes per texel: our float32 RGBA and coverage mask, Blender's copy of the pixels
# (float32 RGBA for a float image), the copy of an existing image's pixels kept to put
# back if the bake fails, and the file buffer when saving.
BYTES_PER_TEXEL = 16 + 1 + 16 + 16 + 16
# The rasteriser's and shader's temporaries for one chunk of candidate texels.
CHUNK_BYTES = CANDIDATES * 400


@dataclass(frozen=True)
class ImageOptions(BakeOptions):
    resolution: int = 1024
    width: int = 0  # 0: the resolution
    height: int = 0
    margin: int = 16
    uv_map: str = ""  # empty: the active render UV map
    float_image: bool = True
    filepath: str = ""
    file_depth: str = ""  # empty or DEFAULT: the format's default (EXR half, PNG/TIFF 8-bit)
    shared: bool = False
    preview_material: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.file_depth == "DEFAULT":
            object.__setattr__(self, "file_depth", "")

    @property
    def size(self) -> tuple[int, int]:
        width = self.width or self.resolution
        height = self.height or self.resolution
        for value, what in ((width, "width"), (height, "height")):
            if not MIN_SIZE <= value <= MAX_SIZE:
                raise BakeError(f"Image {what} {value} is outside {MIN_SIZE}–{MAX_SIZE} pixels")
        return width, height


@dataclass(frozen=True)
class ImageResult(Timed):
    image: str
    objects: tuple[str, ...]
    width: int
    height: int
    covered: int
    margin: int
    degenerate: int
    filepath: str
    notes: tuple[str, ...]
    stages: dict[str, float]


def check_memory(width: int, height: int, images: int = 1) -> None:
    """Refuse, before allocating, a bake whose working memory would pass the limit
    (every image of the bake is held in memory until all are shaded)."""
    needed = images * width * height * BYTES_PER_TEXEL + CHUNK_BYTES
    limit = min(MEMORY_LIMIT, _available_memory())
    if needed > limit:
        raise BakeError(
            f"A {width}×{height} bake needs about {needed / 2**30:.1f} GiB of working memory, more than the "
            f"{limit / 2**30:.1f} GiB it may use: lower the resolution"
        )


def _available_memory() -> int:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not on every platform
        return MEMORY_LIMIT


def image_groups(objects: list, options: ImageOptions) -> list[tuple[str, list]]:
    """Which objects go into which image: one each (``<name>_<object>`` when several), or all into one."""
    name = options.output_name
    if options.shared or len(objects) == 1:
        return [(name, list(objects))]
    return [(f"{name}_{obj.name}", [obj]) for obj in objects]


def output_path(options: ImageOptions, obj_names: list[str], several: bool) -> str:
    """The file for one image: ``{object}``, ``{model}`` and ``{blend}`` are filled in (made
    safe: they cannot leave the folder they stand in); with several images and no
    ``{object}``, the object's name is added before the extension."""
    if not options.filepath:
        return ""
    template = options.filepath
    if several and "{object}" not in template:
        root, ext = os.path.splitext(template)
        template = f"{root}_{{object}}{ext}"
    return paths.fill(template, {"object": "_".join(obj_names), "model": options.model.lower(), "blend": paths.blend_name()})


def steps(inputs: Inputs, options: ImageOptions) -> Steps:
    """Bake every object's texels into its image, yielding the fraction done after each
    chunk of texels; returns one :class:`ImageResult` per image.

    All or nothing: every image is shaded into memory first; only when all are, are the
    images written (and their files saved). Closing the generator before it finishes, or
    a failure while shading, leaves every image and file untouched.
    """
    width, height = options.size
    groups = image_groups(inputs.objects, options)
    check_memory(width, height, len(groups))
    paths = [output_path(options, [o.name for o in members], len(groups) > 1) for _, members in groups]
    plans = []
    for path, (name, members) in zip(paths, groups, strict=True):  # fail before anything is shaded
        if path:
            images.check_output(path, options.file_depth)
        for obj in members:
            images.uv_map_name(obj.data, options.uv_map)
            check_viewer(obj, inputs.lighting)
        plans.append(images.plan_image(name, width, height, options.float_image))
    done, total = 0, sum(len(g) for _, g in groups)
    shaded = []
    for members in (m for _, m in groups):
        clock = Stopwatch()
        rgba = np.zeros((width * height, 4), np.float32)
        filled = np.zeros(width * height, bool)
        degenerate = 0
        notes: list[str] = []
        for obj in members:
            texels = shade_object_texels(obj, inputs, options, rgba, filled, (width, height), clock, notes)
            degenerate += yield from scaled(texels, done, total)
            done += 1
        covered = int(filled.sum())
        grown = extend_margin(rgba, filled, width, height, options.margin)
        clock.lap("margin")
        shaded.append((rgba, covered, grown, degenerate, clock, tuple(dict.fromkeys(notes))))
    written = images.commit_images(
        [(plan, rgba, path, options.file_depth) for plan, path, (rgba, *_) in zip(plans, paths, shaded, strict=True)]
    )
    results = []
    for (_, members), plan, (image, saved, created), (_, covered, grown, degenerate, clock, notes) in zip(
        groups, plans, written, shaded, strict=True
    ):
        if options.preview_material:
            for obj in members:
                uv_map = images.uv_map_name(obj.data, options.uv_map)
                write.show_preview(obj, write.preview_material(image, uv_map))
        clock.lap("write image")
        results.append(ImageResult(
            image.name, tuple(o.name for o in members), width, height, covered, grown, degenerate, saved,
            plan.notes + notes + ((created,) if created else ()),
            clock.stages,
        ))
    return results


TEXEL = np.dtype((np.void, 16))  # one float32 RGBA texel as a single 16-byte record


def store_texels(rgba: np.ndarray, texel: np.ndarray, colors: np.ndarray) -> None:
    """``rgba[texel] = (colors, 1)``, scattering whole 16-byte texels: numpy moves one record
    per index instead of four floats, ~3× faster (measured at 4096²)."""
    block = np.empty((len(texel), 4), np.float32)
    block[:, :3] = colors
    block[:, 3] = 1.0
    rgba.view(TEXEL).reshape(-1)[texel] = block.view(TEXEL).reshape(-1)


def shade_object_texels(
    obj, inputs: Inputs, options: ImageOptions, rgba, filled, size: tuple[int, int], clock: Stopwatch,
    notes: list[str] | None = None,
) -> Steps:
    """Shade every texel that ``obj``'s UV triangles cover, yielding the fraction done;
    returns the number of degenerate UV triangles (the surface's notes go into ``notes``)."""
    model = MODELS[options.model]
    prepared = prepare_surface(obj, inputs, options, smooth=model.smooth, triangles=True, clock=clock)
    if notes is not None:
        notes.extend(prepared.notes)
    uv = images.corner_uvs(prepared.mesh, images.uv_map_name(prepared.mesh, options.uv_map))
    clock.lap("read arrays")
    shader = model.shader(prepared.surface)
    clock.lap("model set-up")
    raster = UVRaster(uv[prepared.surface.triangles], *size)
    clock.lap("raster")
    for chunk in raster.chunks():
        clock.lap("raster")
        colors = shader(chunk.triangle, chunk.bary)
        clock.lap("shading")
        store_texels(rgba, chunk.texel, colors)
        filled[chunk.texel] = True
        clock.lap("store texels")
        yield raster.tested / max(raster.total_rows, 1)
    return raster.degenerate


def reports(results: list[ImageResult], options: ImageOptions) -> list[Report]:
    lines: list[Report] = [("WARNING", note) for r in results for note in r.notes]
    lines += [
        ("WARNING", f"'{r.image}': skipped {plural(r.degenerate, 'triangle')} with no area in the UV map")
        for r in results
        if r.degenerate
    ]
    seconds = sum(r.seconds for r in results)
    first = results[0]
    saved = [r.filepath for r in results if r.filepath]
    lines.append((
        "INFO",
        f"Baked {MODELS[options.model].label} into {plural(len(results), 'image')} ('{first.image}'"
        f"{', …' if len(results) > 1 else ''}) at {first.width}×{first.height}: "
        f"{plural(sum(r.covered for r in results), 'texel')} covered, margin {options.margin} px, {seconds:.2f} s"
        + (f"; saved {', '.join(saved)} (undo leaves the file{'s' if len(saved) > 1 else ''} on disk)" if saved else ""),
    ))
    return lines


TARGET = Target(
    "IMAGE", "Image Texture", "Bake into an image texture through the UV map, texel by texel",
    ImageOptions, steps, reports,
)
