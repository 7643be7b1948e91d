"""The bake pipeline for image textures:

    mesh & scene (bpy) → arrays → samples (UV texels) → model → illumination
    → writer (image datablock, and a file when asked)

Each texel centre inside a UV triangle is one sample (``shading.raster``); the model
shades it (``shading.models.SurfaceShader``); uncovered texels get the margin, then the
image is written in one ``foreach_set``. Nothing is written unless every object of the
image baked without error.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np

from .bake import BakeError, BakeOptions, Stopwatch, require_viewer
from .blender import images, write
from .blender import scene as read
from .blender.lights import SceneLighting
from .shading.margin import extend_margin
from .shading.models import SurfaceShader
from .shading.normals import face_normals, vertex_normals
from .shading.raster import CANDIDATES, UVRaster

MIN_SIZE, MAX_SIZE = 1, 16384
# Working memory a bake may plan for; above it the bake refuses before allocating.
MEMORY_LIMIT = 8 << 30
# Bytes per texel: our float32 RGBA and coverage mask, Blender's copy of the pixels
# (float32 RGBA for a float image) and the file buffer when saving.
BYTES_PER_TEXEL = 16 + 1 + 16 + 16
# The rasteriser's and shader's temporaries for one chunk of candidate texels.
CHUNK_BYTES = CANDIDATES * 400

Progress = Callable[[float], None]


@dataclass(frozen=True)
class ImageResult:
    image: str
    objects: tuple[str, ...]
    width: int
    height: int
    covered: int
    margin: int
    degenerate: int
    filepath: str
    stages: dict[str, float]

    @property
    def seconds(self) -> float:
        return sum(self.stages.values())


def image_size(options: BakeOptions) -> tuple[int, int]:
    width = options.width or options.resolution
    height = options.height or options.resolution
    for value, what in ((width, "width"), (height, "height")):
        if not MIN_SIZE <= value <= MAX_SIZE:
            raise BakeError(f"Image {what} {value} is outside {MIN_SIZE}–{MAX_SIZE} pixels")
    return width, height


def check_memory(width: int, height: int) -> None:
    """Refuse, before allocating, a bake whose working memory would pass the limit."""
    needed = width * height * BYTES_PER_TEXEL + CHUNK_BYTES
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


def image_groups(objects: list, options: BakeOptions) -> list[tuple[str, list]]:
    """Which objects go into which image: one each (``<name>_<object>`` when several), or all into one."""
    name = options.attribute_name
    if options.shared or len(objects) == 1:
        return [(name, list(objects))]
    return [(f"{name}_{obj.name}", [obj]) for obj in objects]


def output_path(options: BakeOptions, image_name: str, obj_names: list[str], several: bool) -> str:
    """The file for one image: ``{object}`` and ``{model}`` are filled in; with several
    images and no ``{object}``, the object's name is added before the extension."""
    if not options.filepath:
        return ""
    path = options.filepath.replace("{model}", options.model.lower())
    if "{object}" in path:
        return path.replace("{object}", "_".join(obj_names))
    if several:
        root, ext = os.path.splitext(path)
        return f"{root}_{'_'.join(obj_names)}{ext}"
    return path


Saver = Callable[[object, np.ndarray, str, BakeOptions], str]


def bake_images(
    objects: list,
    depsgraph,
    scene_lighting: SceneLighting,
    options: BakeOptions,
    progress: Progress | None = None,
    save: Saver | None = None,
) -> list[ImageResult]:
    """Bake every object's texels into its image; returns one result per image."""
    steps = iter_bake_images(objects, depsgraph, scene_lighting, options, save)
    while True:
        try:
            fraction = next(steps)
        except StopIteration as finished:
            return finished.value
        if progress is not None:
            progress(fraction)


def iter_bake_images(
    objects: list, depsgraph, scene_lighting: SceneLighting, options: BakeOptions, save: Saver | None = None
) -> Generator[float, None, list[ImageResult]]:
    """:func:`bake_images` step by step: yields the fraction done after each chunk of
    texels, so a modal operator can show progress and cancel. Closing the generator
    before it finishes leaves the image it was baking untouched: pixels are written only
    once all of an image's objects are shaded."""
    width, height = image_size(options)
    check_memory(width, height)
    groups = image_groups(objects, options)
    for name, members in groups:
        path = output_path(options, name, [o.name for o in members], len(groups) > 1)
        if path:
            images.check_output(path, options)
        for obj in members:  # fail before anything is written
            images.uv_map_name(obj.data, options.uv_map)
            _check_viewer(obj, scene_lighting)
    done, total = 0, sum(len(g) for _, g in groups)
    results = []
    for name, members in groups:
        clock = Stopwatch()
        rgba = np.zeros((width * height, 4), np.float32)
        filled = np.zeros(width * height, bool)
        degenerate = 0
        for obj in members:
            texels = shade_object_texels(obj, depsgraph, scene_lighting, options, rgba, filled, width, height, clock)
            degenerate += yield from _scaled(texels, done, total)
            done += 1
        covered = int(filled.sum())
        grown = extend_margin(rgba, filled, width, height, options.margin)
        clock.lap("margin")
        image = images.target_image(name, width, height, options.float_image)
        images.write_image(image, rgba, options.float_image)
        if options.preview_material:
            for obj in members:
                uv_map = images.uv_map_name(obj.data, options.uv_map)
                write.show_preview(obj, write.preview_material(image, uv_map))
        clock.lap("write image")
        path = output_path(options, name, [o.name for o in members], len(groups) > 1)
        if path and save is not None:
            path = save(image, rgba.reshape(height, width, 4), path, options)
            clock.lap("save file")
        results.append(
            ImageResult(image.name, tuple(o.name for o in members), width, height, covered, grown, degenerate, path, clock.stages)
        )
    return results


def _check_viewer(obj, scene_lighting: SceneLighting) -> None:
    materials, rows = read.read_materials(obj, read.face_material_indices(obj.data))
    require_viewer(obj, dataclasses.replace(scene_lighting.lighting, materials=materials), rows)


def _scaled(steps: Generator[float, None, int], done: int, total: int) -> Generator[float, None, int]:
    """One object's fractions as fractions of the whole bake; returns what ``steps`` returns."""
    while True:
        try:
            fraction = next(steps)
        except StopIteration as finished:
            return finished.value
        yield (done + fraction) / total


TEXEL = np.dtype((np.void, 16))  # one float32 RGBA texel as a single 16-byte record


def store_texels(rgba: np.ndarray, texel: np.ndarray, colors: np.ndarray) -> None:
    """``rgba[texel] = (colors, 1)``, scattering whole 16-byte texels: numpy moves one record
    per index instead of four floats, ~3× faster (measured at 4096²)."""
    block = np.empty((len(texel), 4), np.float32)
    block[:, :3] = colors
    block[:, 3] = 1.0
    rgba.view(TEXEL).reshape(-1)[texel] = block.view(TEXEL).reshape(-1)


def shade_object_texels(
    obj, depsgraph, scene_lighting, options: BakeOptions, rgba, filled, width: int, height: int, clock: Stopwatch
) -> Generator[float, None, int]:
    """Shade every texel that ``obj``'s UV triangles cover, yielding the fraction done;
    returns the number of degenerate UV triangles."""
    evaluated = read.evaluated_mesh(obj, depsgraph)
    uv_name = images.uv_map_name(evaluated, options.uv_map)
    arrays = read.read_object(obj, evaluated, corner_normals=options.normal_source == "MESH")
    geometry = arrays.mesh
    lighting = dataclasses.replace(scene_lighting.lighting, materials=arrays.materials)
    triangles, triangle_face = images.triangles(evaluated)
    uv = images.corner_uvs(evaluated, uv_name)
    clock.lap("read arrays")
    faces = face_normals(geometry)
    if options.normal_source == "MESH":
        corner_normals = geometry.corner_normals
    else:
        normals, _ = vertex_normals(geometry, options.weighting, faces, fallback=arrays.fallback_normals)
        corner_normals = np.take(normals, geometry.corner_verts, axis=0)
    shader = SurfaceShader(options.model, geometry, triangles, triangle_face, corner_normals, lighting, faces)
    clock.lap("normals")
    raster = UVRaster(uv[triangles], width, height)
    clock.lap("raster")
    for chunk in raster.chunks():
        clock.lap("raster")
        colors = shader(chunk.triangle, chunk.bary)
        clock.lap("shading")
        store_texels(rgba, chunk.texel, colors)
        filled[chunk.texel] = True
        clock.lap("store texels")
        yield raster.tested / max(raster.total_candidates, 1)
    return raster.degenerate

