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
import time
from dataclasses import dataclass

import numpy as np

from ..blender import images, paths, write
from ..blender import scene as read
from ..errors import BakeError
from ..shading import parallel, raster_cache
from ..shading.color import byte_cost
from ..shading.margin import extend_margin
from ..shading.models import MODELS
from ..surface import BakeOptions, Inputs, Stopwatch, check_not_instances, check_viewer, prepare_surface
from . import memory
from .base import Report, Steps, Target, Timed, describe_byte_cost, plural, scaled

MIN_SIZE, MAX_SIZE = 1, 16384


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
    overlapped: int
    filepath: str
    notes: tuple[str, ...]  # where the existing image differs from what was asked
    created: str  # the report line of a folder created for the file, or ""
    byte_cost: tuple[float, float] | None  # 8-bit image or file: (share clipped, largest error)
    stages: dict[str, float]


def image_groups(objects: list, options: ImageOptions) -> list[tuple[str, list]]:
    """Which objects go into which image. One rule, whatever the selection's size: without
    a name each object gets its own image '<Model>_<object>'; a name given is used as it is
    for one object and as '<name>_<object>' for several; Shared Image bakes all of them
    into the one image '<name or Model>'."""
    if options.shared:
        return [(options.output_name, list(objects))]
    if options.name and len(objects) == 1:
        return [(options.name, list(objects))]
    return [(f"{options.output_name}_{obj.name}", [obj]) for obj in objects]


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


def _check_distinct(paths_: list[str], groups: list[tuple[str, list]]) -> None:
    """Two images must not be saved to one file (object names that differ only in characters
    a path cannot hold, like 'a/b' and 'a_b', fill {object} alike)."""
    seen: dict[str, str] = {}
    for path, (name, _) in zip(paths_, groups, strict=True):
        if not path:
            continue
        key = str(paths.absolute(path))
        if key in seen:
            raise BakeError(
                f"The images '{seen[key]}' and '{name}' would both be saved as {key}: "
                "rename one of the objects, or put {object} where their names differ"
            )
        seen[key] = name


def steps(inputs: Inputs, options: ImageOptions) -> Steps:
    """Bake every object's texels into its image, yielding the fraction done after each
    chunk of texels; returns one :class:`ImageResult` per image.

    All or nothing: every image is shaded into memory first; only when all are, are the
    images written (and their files saved). Closing the generator before it finishes, or
    a failure while shading, leaves every image and file untouched.
    """
    width, height = options.size
    groups = image_groups(inputs.objects, options)
    paths_ = [output_path(options, [o.name for o in members], len(groups) > 1) for _, members in groups]
    _check_distinct(paths_, groups)
    plans, formats = [], []  # formats: each file's (format, depth), or None
    for path, (name, members) in zip(paths_, groups, strict=True):  # fail before anything is shaded
        formats.append(images.check_output(path, options.file_depth) if path else None)
        for obj in members:
            check_not_instances(obj, inputs.depsgraph, read.evaluated_mesh(obj, inputs.depsgraph))
            images.uv_map_name(obj.data, options.uv_map)
            check_viewer(obj, inputs.lighting)
        plans.append(images.plan_image(name, width, height, options.float_image, path))
    memory.check(
        memory.image_bake_bytes(width * height, [(p.float_buffer, p.exists) for p in plans], formats),
        f"A {width}×{height} bake of {len(plans)} image{'s' if len(plans) > 1 else ''}", "lower the resolution",
    )
    done, total = 0, sum(len(g) for _, g in groups)
    shaded = []
    for members in (m for _, m in groups):
        clock = Stopwatch()
        rgba = np.zeros((width * height, 4), np.float32)
        filled = np.zeros(width * height, bool)
        degenerate = overlapped = 0
        notes: list[str] = []
        for obj in members:
            texels = shade_object_texels(obj, inputs, options, rgba, filled, (width, height), clock, notes)
            counts = yield from scaled(texels, done, total)
            degenerate, overlapped = degenerate + counts.degenerate, overlapped + counts.overlapped
            done += 1
        covered = int(filled.sum())
        grown = extend_margin(rgba, filled, width, height, options.margin)
        if options.scale != 1.0:
            rgba[:, :3] *= np.float32(options.scale)
        clock.lap("margin")
        shaded.append((rgba, covered, grown, degenerate, overlapped, clock, tuple(dict.fromkeys(notes))))
    written = images.commit_images(
        [(plan, rgba, path, options.file_depth) for plan, path, (rgba, *_) in zip(plans, paths_, shaded, strict=True)]
    )
    results = []
    for (_, members), plan, file, (image, saved, created), (rgba, covered, grown, degenerate, overlapped, clock, notes) in zip(
        groups, plans, formats, written, shaded, strict=True
    ):
        if options.preview_material:
            for obj in members:
                uv_map = images.uv_map_name(obj.data, options.uv_map)
                write.show_preview(obj, write.preview_material(image, uv_map))
        eight_bit = not plan.float_buffer or (file is not None and file[1] == "8")
        cost = byte_cost(rgba[:, :3], rgba[:, 3] > 0) if eight_bit else None
        clock.lap("write image")
        results.append(ImageResult(
            image.name, tuple(o.name for o in members), width, height, covered, grown, degenerate, overlapped, saved,
            plan.notes + notes, created, cost, clock.stages,
        ))
    return results


@dataclass(frozen=True)
class TexelCounts:
    degenerate: int  # UV triangles with no area, skipped
    overlapped: int  # texels covered by more than one triangle (the last one shaded wins)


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
    returns the counts of degenerate UV triangles and of texels covered twice (the surface's
    notes go into ``notes``)."""
    model = MODELS[options.model]
    prepared = prepare_surface(obj, inputs, options, smooth=model.smooth, triangles=True, clock=clock)
    if notes is not None:
        notes.extend(prepared.notes)
    uv = images.corner_uvs(prepared.mesh, images.uv_map_name(prepared.mesh, options.uv_map))
    clock.lap("read arrays")
    shader = model.shader(prepared.surface)
    clock.lap("model set-up")
    raster, layout, key = raster_cache.raster_for(uv[prepared.surface.triangles], *size)
    clock.lap("raster")
    if layout is not None:  # the same triangles' UVs at this size were rasterised before
        blocks, total = [[chunk] for chunk in layout.chunks], len(layout.chunks)
    else:
        blocks = raster.blocks()
        total = max(len(blocks), 1)

    def shade_block(block) -> tuple[list, float, float]:
        # On a worker: the block's texels (unless cached) and their colours; with the
        # seconds of each, so the bake's stages still say where the time went.
        start = time.perf_counter()
        chunks = block if layout is not None else raster.block_samples(block)
        rastered = time.perf_counter()
        shaded = [(chunk, shader(chunk.triangle, chunk.bary)) for chunk in chunks]
        return shaded, rastered - start, time.perf_counter() - rastered

    # Texels written more than once (overlapping UVs): the writes beyond the texels covered.
    writes, covered_before, done = 0, int(np.count_nonzero(filled)), 0
    kept, kept_bytes = ([] if layout is None else None), 0
    for shaded, raster_s, shading_s in parallel.ordered(shade_block, blocks):
        clock.split(("raster", raster_s), ("shading", shading_s))
        for k, (chunk, colors) in enumerate(shaded):  # stored in order: the last triangle shaded wins, as on one thread
            writes += len(chunk.texel)
            store_texels(rgba, chunk.texel, colors)
            filled[chunk.texel] = True
            if kept is not None:  # keep the layout for the cache only while it fits in it
                kept.append(chunk)
                kept_bytes += chunk.texel.nbytes + chunk.triangle.nbytes + chunk.bary.nbytes
                if kept_bytes > raster_cache.MAX_BYTES:
                    kept = None
            clock.lap("store texels")
            yield (done + (k + 1) / len(shaded)) / total
        done += 1
    if layout is None:
        layout = raster_cache.RasterLayout(tuple(kept or ()), raster.degenerate, raster.total_rows)
        if kept is not None:
            raster_cache.store(key, layout)
    return TexelCounts(layout.degenerate, writes - (int(np.count_nonzero(filled)) - covered_before))


def reports(results: list[ImageResult], options: ImageOptions) -> list[Report]:
    lines: list[Report] = [("WARNING", note) for r in results for note in r.notes]
    lines += [("INFO", r.created) for r in results if r.created]
    lines += [("INFO", f"'{r.image}' in 8 bits: {describe_byte_cost(*r.byte_cost)}") for r in results if r.byte_cost]
    lines += [
        ("WARNING", f"'{r.image}': skipped {plural(r.degenerate, 'triangle')} with no area in the UV map")
        for r in results
        if r.degenerate
    ]
    lines += [
        ("WARNING", f"'{r.image}': {plural(r.overlapped, 'texel')} covered by more than one triangle (overlapping "
                    "UVs, e.g. a Mirror or Array modifier): each shows the last triangle shaded")
        for r in results
        if r.overlapped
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
