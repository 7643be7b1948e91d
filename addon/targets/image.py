"""The image-texture target:

    mesh & scene (bpy) → arrays → samples (UV texels) → model → illumination
    → writer (image datablock, and a file when asked)

Each texel centre inside a UV triangle is one sample (``shading.raster``); the model's
shader lights it; uncovered texels get the margin, then the image is written in one
``foreach_set``, and saved when a file is asked for. Nothing is written unless every
object of the image baked without error.
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..blender import images, paths, udim, write
from ..blender import scene as read
from ..errors import BakeError
from ..shading import parallel, raster_cache
from ..shading import udim as udim_tiles
from ..shading.color import byte_cost, opaque_rgba
from ..shading.equation import TERM_IDS, Outputs
from ..shading.margin import extend_margin
from ..shading.models import MODELS, add_fallback, describe_fallback
from ..shading.vectors import column_bounds
from ..surface import BakeOptions, Inputs, Output, Stopwatch, check_not_instances, check_viewer, prepare_surface
from . import memory
from .base import Report, Steps, Target, Timed, describe_byte_cost, describe_rays, describe_terms, plural, scaled

MIN_SIZE, MAX_SIZE = 1, 16384


PACK_CHANNELS = ("pack_r", "pack_g", "pack_b")


@dataclass(frozen=True)
class ImageOptions(BakeOptions):
    resolution: int = 1024
    width: int = 0  # 0: the resolution
    height: int = 0
    margin: int = 16
    uv_map: str = ""  # empty: the active render UV map
    float_image: bool = True
    filepath: str = ""
    file_depth: str = "DEFAULT"  # DEFAULT (or empty): the format's default (EXR half, PNG/TIFF 8-bit); stored as ""
    shared: bool = False
    preview_material: bool = False
    udim: bool = False  # bake each UV tile into its tile of a tiled image (an existing tiled image always is)
    # Channel packing: the term whose luminance each of R, G, B holds ("NONE": 0); all NONE: not packed.
    pack_r: str = "NONE"
    pack_g: str = "NONE"
    pack_b: str = "NONE"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.file_depth == "DEFAULT":
            object.__setattr__(self, "file_depth", "")
        packed = self.packed_terms
        for channel, term in zip("RGB", packed, strict=True):
            if term != "NONE" and term not in self.terms:
                raise BakeError(f"Pack {channel} is the {term.lower()} term, which Terms leaves out: add it to Terms")
        if any(t != "NONE" for t in packed) and self.split_terms:
            raise BakeError("Packed channels put the terms into one image, Split Terms into one image each: choose one")

    @property
    def packed_terms(self) -> tuple[str, str, str]:
        return tuple(getattr(self, name) for name in PACK_CHANNELS)

    @property
    def packing(self) -> bool:
        return any(t != "NONE" for t in self.packed_terms)

    @property
    def outputs(self) -> Outputs:
        if not self.packing:
            return super().outputs
        return Outputs(tuple((t,) for t in TERM_IDS if t in self.packed_terms))

    @property
    def written(self) -> tuple[Output, ...]:
        if not self.packing:
            return super().written
        groups = [g[0] for g in self.outputs.groups]
        return (Output(group=None, channels=tuple(None if t == "NONE" else groups.index(t) for t in self.packed_terms)),)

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
    tiles: tuple[int, ...] = ()  # UDIM: the tiles baked
    kept_tiles: tuple[int, ...] = ()  # UDIM: the image's other tiles, left as they were
    fallback: tuple[int, int, int] | None = None  # FAST_PHONG: models.Shader.fallback's counts
    output: str = ""  # the label of the bake's output it holds ("" for the bake, "Diffuse" for a split term)
    # Wall seconds of the whole bake this image is part of, planning to the last file saved:
    # what the user waited for (the same for every image of one bake; the groups' ``stages``
    # hold only each group's own work and add up to less).
    bake_seconds: float = 0.0


def image_groups(objects: list, options: ImageOptions, base: str | None = None) -> list[tuple[str, list]]:
    """Which objects go into which image. One rule, whatever the selection's size: without
    a name each object gets its own image '<Model>_<object>'; a name given is used as it is
    for one object and as '<name>_<object>' for several; Shared Image bakes all of them
    into the one image '<name or Model>'. ``base``: the name's part before the object's
    (a split term's '<name> Diffuse'), by default the bake's name."""
    name = options.output_name if base is None else base
    if options.shared:
        return [(name, list(objects))]
    if options.name and len(objects) == 1:
        return [(name, list(objects))]
    return [(f"{name}_{obj.name}", [obj]) for obj in objects]


def output_path(options: ImageOptions, obj_names: list[str], several: bool, output: Output | None = None) -> str:
    """The file for one image: ``{object}``, ``{model}`` and ``{blend}`` are filled in (made
    safe: they cannot leave the folder they stand in); with several images and no
    ``{object}``, the object's name is added before the extension; a split term's image
    adds its term ('_diffuse') there too."""
    if not options.filepath:
        return ""
    template = options.filepath
    if several and "{object}" not in template:
        root, ext = os.path.splitext(template)
        template = f"{root}_{{object}}{ext}"
    path = paths.fill(template, {"object": "_".join(obj_names), "model": options.model.lower(), "blend": paths.blend_name()})
    if output is not None and output.label:
        root, ext = os.path.splitext(path)
        path = f"{root}_{output.label.lower()}{ext}"
    return path


def _check_distinct(images: list[PlannedImage]) -> None:
    """Two images must not be saved to one file (object names that differ only in characters
    a path cannot hold, like 'a/b' and 'a_b', fill {object} alike)."""
    seen: dict[str, str] = {}
    for image in images:
        if not image.path:
            continue
        key = str(paths.absolute(image.path))
        if key in seen:
            raise BakeError(
                f"The images '{seen[key]}' and '{image.name}' would both be saved as {key}: "
                "rename one of the objects, or put {object} where their names differ"
            )
        seen[key] = image.name


# --- the steps: plan, shade, commit -------------------------------------------------------


@dataclass
class PlannedImage:
    """One image the bake writes, checked before anything is shaded: its name and file, and
    how (``plan``: an ordinary or a tiled image; ``file``: the file's (format, depth), or None)."""

    name: str
    path: str
    tiled: bool
    output: Output
    plan: images.ImagePlan | None = None
    file: tuple[str, str] | None = None


@dataclass
class PlannedGroup:
    """Objects shaded together (their images are the pass's outputs), the UDIM tiles their
    UVs may reach, and the notes of the plan."""

    members: list
    images: list[PlannedImage]
    tiles: np.ndarray
    notes: list[str]
    uv_areas: list[float] = field(default_factory=list)  # each member's UV area (for the memory estimate)


@dataclass
class ShadedGroup:
    """A group's images shaded into memory: per image, tile number → (W·H, 4) RGBA."""

    planned: PlannedGroup
    baked: list[dict[int, np.ndarray]]
    covered: int
    margin: int
    degenerate: int
    overlapped: int
    clock: Stopwatch
    notes: tuple[str, ...]
    fallback: tuple[int, int, int] | None


def plan(inputs: Inputs, options: ImageOptions) -> list[PlannedGroup]:
    """Every image's name, file and plan, and the tiles each group's UVs reach: everything
    checked, nothing written."""
    width, height = options.size
    outputs = options.written
    named = [image_groups(inputs.objects, options, o.name(options.output_name)) for o in outputs]
    groups = []
    for index, (_, members) in enumerate(named[0]):
        planned = []
        for output, names in zip(outputs, named, strict=True):
            name = names[index][0]
            tiled = options.udim or udim.is_tiled(name)
            path = output_path(options, [o.name for o in members], len(named[0]) > 1, output)
            planned.append(PlannedImage(name, udim.udim_path(path) if tiled else path, tiled, output))
        groups.append(PlannedGroup(members, planned, np.array([udim_tiles.FIRST]), []))
    _check_distinct([image for group in groups for image in group.images])
    for group in groups:  # fail before anything is shaded
        tiled = any(image.tiled for image in group.images)
        reach = []
        for obj in group.members:
            mesh = read.evaluated_mesh(obj, inputs.depsgraph)
            check_not_instances(obj, inputs.depsgraph, mesh)
            uv_map = images.uv_map_name(obj.data, options.uv_map, obj.name)
            check_viewer(obj, inputs.lighting, options.outputs)
            problem = write.preview_problem(obj) if options.preview_material else None
            if problem:
                raise BakeError(problem)
            uv = images.corner_uvs(mesh, uv_map)
            reach.append(_uv_tiles(mesh, uv, obj.name, tiled, group.notes, (width, height)))
            group.uv_areas.append(memory.face_uv_area(uv, read.face_start_array(mesh)))
        if tiled:
            group.tiles = np.unique(np.concatenate(reach)) if reach else np.empty(0, np.int64)
        for image in group.images:
            if image.tiled:
                image.plan = udim.plan_tiled(image.name, width, height, options.float_image, image.path,
                                             options.file_depth, group.tiles)
                image.file = (image.plan.file_format, image.plan.depth)
            else:
                image.file = images.check_output(image.path, options.file_depth) if image.path else None
                image.plan = images.plan_image(image.name, width, height, options.float_image, image.path)
    return groups


def shade(inputs: Inputs, options: ImageOptions, groups: list[PlannedGroup]) -> Steps:
    """Shade every group's texels into memory, yielding the fraction done; returns its
    :class:`ShadedGroup` list. Nothing is written."""
    width, height = options.size
    done, total = 0, sum(len(g.members) for g in groups)
    shaded = []
    for group in groups:
        clock = Stopwatch()
        notes = group.notes
        offsets = [udim_tiles.tile_offset(n) for n in group.tiles]
        # Per tile, one coverage mask and per image an RGBA buffer: the images of a pass share the coverage.
        buffers = [([np.empty((width * height, 4), np.float32) for _ in group.images], np.empty(width * height, bool))
                   for _ in offsets]
        ready = parallel.background(_zero, [a for rgbas, filled in buffers for a in (*rgbas, filled)])
        degenerate = overlapped = 0
        fallback = None
        for obj in group.members:
            texels = shade_object_texels(obj, inputs, options, buffers, (width, height), clock, notes, offsets,
                                         [image.output for image in group.images], ready)
            counts = yield from scaled(texels, done, total)
            degenerate, overlapped = degenerate + counts.degenerate, overlapped + counts.overlapped
            fallback = add_fallback(fallback, counts.fallback)
            done += 1
        ready()
        covered, grown = 0, 0
        baked: list[dict[int, np.ndarray]] = [{} for _ in group.images]
        for number, (rgbas, filled) in zip(group.tiles, buffers, strict=True):
            tile_covered = int(np.count_nonzero(filled))  # 0.8 ms against 5.8 for sum() at 4096²
            if not tile_covered and len(group.tiles) > 1:
                continue  # a tile only a sliver's box reached: nothing to bake there
            covered += tile_covered
            for k, rgba in enumerate(rgbas):
                mask = filled.copy() if k < len(rgbas) - 1 else filled  # each image grows its own margin
                grown_here = extend_margin(rgba, mask, width, height, options.margin)  # per tile: never across tiles
                if options.scale != 1.0:
                    rgba[:, :3] *= np.float32(options.scale)
                baked[k][int(number)] = rgba
            grown += grown_here
        del buffers
        for image in group.images:
            if image.name in inputs.images:  # read as a texture by this bake (keyed by name_full: a local image's name)
                notes.append(f"'{image.name}' is a texture this bake read Od from: it now holds the lit result, which "
                             "the next bake would read as Od (bake into another image to keep the texture)")
        if not covered:  # an empty image is no bake: say why, before anything is written
            raise BakeError(images.no_texel_error(group.members, inputs.depsgraph, options.uv_map, (width, height),
                                                  any(image.tiled for image in group.images)))
        clock.lap("margin")
        shaded.append(ShadedGroup(group, baked, covered, grown, degenerate, overlapped, clock,
                                  tuple(dict.fromkeys(notes)), fallback))
    return shaded


def commit(shaded: list[ShadedGroup], options: ImageOptions, started: float | None = None) -> list[ImageResult]:
    """Write every image (and its files): all of them, or on a failure none. ``started``: the
    bake's ``perf_counter()`` at its start, for the wall time its results report."""
    written = [(group, image, baked) for group in shaded for image, baked in zip(group.planned.images, group.baked,
                                                                                  strict=True)]
    writing = time.perf_counter()
    for _, image, baked in written:
        if image.tiled:
            image.plan = image.plan.with_tiles(baked)
    tiled_results, rollback = udim.commit_tiled([(i.plan, b) for _, i, b in written if i.tiled]) \
        if any(i.tiled for _, i, _ in written) else ([], lambda: None)
    try:
        plain_results = images.commit_images([(i.plan, b[udim_tiles.FIRST], i.path, options.file_depth)
                                              for _, i, b in written if not i.tiled])
    except BaseException:
        rollback()
        raise
    # Every image was written in one call: each group is charged its images' share (they
    # have the same size), not the other groups' shading since its own ended.
    writing = time.perf_counter() - writing
    for group in shaded:
        group.clock.add("write image", writing * len(group.planned.images) / len(written))
    results = []
    for group, image, baked in written:
        group.clock.resume()
        datablock, saved, created = tiled_results.pop(0) if image.tiled else plain_results.pop(0)
        if options.preview_material and image is group.planned.images[0]:  # the preview shows the first output
            for obj in group.planned.members:
                uv_map = images.uv_map_name(obj.data, options.uv_map, obj.name)
                write.show_preview(obj, write.preview_material(datablock, uv_map))
        # A file decides the depth the image reads back; without one, the image's own depth.
        eight_bit = image.file[1] == "8" if image.file is not None else not image.plan.float_buffer
        cost = _tiles_byte_cost(list(baked.values())) if eight_bit else None
        group.clock.lap("write image")
        is_tiled = isinstance(image.plan, udim.TiledPlan)
        width, height = options.size
        results.append(ImageResult(
            datablock.name, tuple(o.name for o in group.planned.members), width, height, group.covered, group.margin,
            group.degenerate, group.overlapped, saved, image.plan.notes + group.notes, created, cost, group.clock.stages,
            tuple(sorted(baked)) if is_tiled else (), image.plan.kept if is_tiled else (), fallback=group.fallback,
            output=image.output.label,
        ))
    if started is not None:  # every image of the bake reports the bake's one wall time, taken at its end
        seconds = time.perf_counter() - started
        results = [replace(r, bake_seconds=seconds) for r in results]
    return results


def steps(inputs: Inputs, options: ImageOptions) -> Steps:
    """Bake every object's texels into its images, yielding the fraction done after each
    chunk of texels; returns one :class:`ImageResult` per image.

    All or nothing: every image is planned and checked (:func:`plan`), then shaded into
    memory (:func:`shade`); only when all are, are the images written and their files
    saved (:func:`commit`). Closing the generator before it finishes, or a failure while
    shading, leaves every image and file untouched. A group's objects are shaded once for
    all of its images (split terms: one image per term, from one pass).

    UDIM: an image is tiled when ``options.udim`` is on or the image of that name is tiled
    already; each tile its objects' UVs reach is baked from the UVs shifted by the tile's
    offset (``shading.udim``), with its own margin, and written by ``blender.udim``.
    """
    started = time.perf_counter()
    width, height = options.size
    groups = plan(inputs, options)
    # An existing image's pixels are in the baseline only at the bake's size (a resize makes
    # them anew: a 64² image baked at 16384² went past the limit its new image was refused at).
    entries = [(i.plan.float_buffer, i.plan.pixels_held) for g in groups for i in g.images for _ in g.tiles]
    # One raster layout per object and tile (the images of one pass share it), covering at most its UV area.
    covered = [int(min(area, 1.0) * width * height) for g in groups for area in g.uv_areas for _ in g.tiles]
    memory.check(
        memory.image_bake_bytes(width * height, entries, [i.file for g in groups for i in g.images for _ in g.tiles],
                                covered),
        f"A {width}×{height} bake of "
        f"{plural(len(entries), 'image' if not any(i.tiled for g in groups for i in g.images) else 'image tile')}",
        "lower the resolution",
    )
    memory.check_rays(inputs, options)
    shaded = yield from shade(inputs, options, groups)
    return commit(shaded, options, started)


def _tiles_byte_cost(tiles: list[np.ndarray]) -> tuple[float, float]:
    """:func:`byte_cost` over every tile's covered texels, a tile at a time (no copy of
    them all): the clipped share weighted by each tile's values, the largest error over all."""
    costs = [(byte_cost(rgba[:, :3], rgba[:, 3] > 0), 3 * int(np.count_nonzero(rgba[:, 3] > 0))) for rgba in tiles]
    values = sum(count for _, count in costs)
    share = sum(cost[0] * count for cost, count in costs) / values if values else 0.0
    return share, max(cost[1] for cost, _ in costs)


def _uv_tiles(mesh, uv: np.ndarray, name: str, tiled: bool, notes: list[str], size: tuple[int, int]) -> np.ndarray:
    """The UDIM tiles the mesh's UV triangles may cover (a UDIM bake), or a note when an
    ordinary image bake of ``size`` would lose UVs outside 0–1 (``uv``: its corners' UVs)."""
    if not tiled:
        # The outermost texel centres lie half a texel inside the image: UVs past 0–1 by less
        # than that lose nothing (Smart UV Project's reach to −4.4e-8, its rounding).
        slack = 0.5 / np.asarray(size, np.float64)
        if len(uv) and _past_unit_square(uv, slack):
            notes.append(f"'{name}': UVs reach outside 0–1, which an ordinary image does not hold: turn on UDIM to bake "
                         "each UV tile into its tile of a tiled image")
        return np.array([udim_tiles.FIRST])
    corners, _ = images.triangles(mesh)
    tiles, outside = udim_tiles.candidate_tiles(uv[corners])
    if outside:
        notes.append(f"'{name}': {plural(outside, 'UV triangle')} reach past the UDIM tiles (u < 0, u > 10 or v < 0): "
                     "those parts bake nothing")
    return tiles


def _past_unit_square(uv: np.ndarray, slack: np.ndarray) -> bool:
    """Whether any of (N, 2) ``uv`` lies past 0–1 by more than ``slack`` (u, v)."""
    low, high = column_bounds(uv)
    return bool(np.any(low < -slack) or np.any(high > 1.0 + slack))


@dataclass(frozen=True)
class TexelCounts:
    degenerate: int  # UV triangles with no area, skipped
    overlapped: int  # texels covered by more than one triangle (the last one shaded wins)
    fallback: tuple[int, int, int] | None = None  # the shader's (models.Shader.fallback)


TEXEL = np.dtype((np.void, 16))  # one float32 RGBA texel as a single 16-byte record


def store_texels(rgba: np.ndarray, texel: np.ndarray, block: np.ndarray) -> None:
    """``rgba[texel] = block`` for (S, 4) float32 ``block`` (``opaque_rgba``), scattering whole
    16-byte texels: numpy moves one record per index instead of four floats, ~3× faster
    (measured at 4096²)."""
    rgba.view(TEXEL).reshape(-1)[texel] = block.view(TEXEL).reshape(-1)


def _zero(arrays: list[np.ndarray]) -> None:
    """Fill the image buffers with zeros (no texel, alpha 0). Fresh memory is faulted in page
    by page on its first write: 150–220 ms for a 256 MB buffer here (4 KB pages; with huge
    pages, their compaction took 490), so a 4096² bake's first stores paid for it. The fill
    runs on the pool while the calling thread reads the mesh and sets its model up, which
    keep one core busy only; its stores wait for it (``ready``)."""
    for array in arrays:
        array.fill(0)


def shade_object_texels(
    obj, inputs: Inputs, options: ImageOptions, buffers, size: tuple[int, int], clock: Stopwatch,
    notes: list[str] | None = None, offsets=((0, 0),), outputs: list[Output] | None = None,
    ready: Callable[[], object] = lambda: None,
) -> Steps:
    """Shade every texel that ``obj``'s UV triangles cover, into each (rgbas, filled) of
    ``buffers``: the tile at the matching (u, v) of ``offsets``, rasterised from the UVs
    shifted by it (clipped to the tile: a texel belongs to one tile), one RGBA buffer per
    image of ``outputs`` (what each holds of the pass). Yields the fraction done; returns
    the counts of degenerate UV triangles and of texels covered twice (the surface's notes
    go into ``notes``)."""
    outputs = outputs or [Output()]
    model = MODELS[options.model]
    read_uv: dict[str, object] = {}

    def start_raster(mesh, triangle_corners) -> None:
        # The first tile's raster needs only the UVs: its set-up starts on the pool here and
        # runs while this thread computes the normals and the model's set-up, which need
        # neither (one core each; the bench sphere at 1024²: ~60 ms of each).
        uv = images.corner_uvs(mesh, images.uv_map_name(mesh, options.uv_map, obj.name))
        # take, not uv[triangle_corners]: 0.8 against 7.0 ms (the bench sphere's 195,840 triangles)
        read_uv["triangles"] = triangle_uv = np.take(uv, triangle_corners, axis=0)
        if offsets:  # (a UDIM bake whose UVs reach no tile has none)
            read_uv["raster"] = raster_cache.raster_on_pool(_tile_uv(triangle_uv, offsets[0]), *size)

    prepared = prepare_surface(obj, inputs, options, smooth=model.smooth, triangles=True, clock=clock,
                               after_read=start_raster)
    if notes is not None:
        notes.extend(prepared.notes)
    triangle_uv = read_uv["triangles"]
    # The texels each triangle will cover, about: its UV area times the image's (fast Phong
    # shades the small ones by exact Phong, which costs less there; the raster cache judges
    # a layout's size by their sum). The same in every tile.
    texels = memory.triangle_texels(triangle_uv, *size)
    covered = memory.covered_of(texels, *size)
    shader = model.shader(replace(prepared.surface, samples_per_triangle=texels))
    clock.lap("model set-up")
    degenerate = overlapped = 0
    for index, ((rgbas, filled), offset) in enumerate(zip(buffers, offsets, strict=True)):
        tile_uv = _tile_uv(triangle_uv, offset)
        raster = read_uv["raster"] if index == 0 else functools.partial(raster_cache.raster_for, tile_uv, *size)
        counted = yield from scaled(shade_tile(shader, tile_uv, size, rgbas, filled, clock, outputs, ready,
                                               raster, covered), index, len(buffers))
        degenerate = counted[0]  # the same triangles in every tile
        overlapped += counted[1]
    return TexelCounts(degenerate, overlapped, shader.fallback)


def _tile_uv(triangle_uv: np.ndarray, offset) -> np.ndarray:
    """The UV triangles shifted into the tile at ``offset`` (u, v): the tile's own 0–1 square."""
    return triangle_uv - np.asarray(offset, np.float64) if any(offset) else triangle_uv


def shade_tile(shader, uv: np.ndarray, size: tuple[int, int], rgbas: list, filled, clock: Stopwatch,
               outputs: list[Output], ready: Callable[[], object], raster: Callable[[], tuple], covered: int) -> Steps:
    """Shade the texels the UV triangles ``uv`` cover in one image (or UDIM tile) per output
    (``rgbas``, one buffer each; ``filled``, their coverage), yielding the fraction done;
    returns (degenerate UV triangles, texels written more than once).

    The UV layout comes from the raster cache when these UVs were rasterised at this size
    before, else from a new raster (then kept in the cache when it fits). Blocks of rows are
    rasterised and shaded on the thread pool (``shading.parallel``) and stored here in their
    order, so the image is the same bit for bit on any number of threads. ``raster``: gives
    ``raster_cache.raster_for(uv, *size)`` (begun earlier on the pool, for the first tile);
    ``covered``: the texels ``uv`` cover, about (``memory.covered_of``); ``ready``: waits for
    the buffers' zeroing."""
    raster, layout, key = raster()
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
        # Made opaque here, on the worker: the main thread, which stores the chunks one after
        # another, then only scatters them. One pass, each output's colours taken from it.
        shaded = []
        for chunk in chunks:
            values = shader(chunk.triangle, chunk.bary)
            shaded.append((chunk, [opaque_rgba(output.rgb(values)) for output in outputs]))
        return shaded, rastered - start, time.perf_counter() - rastered

    ready()  # the buffers zeroed (on the pool since the group began)
    # Texels written more than once (overlapping UVs): the writes beyond the texels covered.
    writes, covered_before, done = 0, int(np.count_nonzero(filled)), 0
    # The layout is kept for the cache only when it will fit there: judged beforehand from the
    # UV area, so that a layout too large (the bench sphere at 4096²: 670 MB) holds no chunk
    # while the bake runs (they are freed and their memory reused), and judged again as it grows.
    expected = raster_cache.LAYOUT_TEXEL_BYTES * covered
    kept = [] if layout is None and expected <= raster_cache.MAX_BYTES else None
    kept_bytes = 0
    for shaded, raster_s, shading_s in parallel.ordered(shade_block, blocks):
        clock.split(("raster", raster_s), ("shading", shading_s))
        for k, (chunk, opaque_blocks) in enumerate(shaded):  # stored in order: the last triangle shaded wins, as on one thread
            writes += len(chunk.texel)
            for rgba, opaque_block in zip(rgbas, opaque_blocks, strict=True):
                store_texels(rgba, chunk.texel, opaque_block)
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
        layout = raster_cache.RasterLayout(tuple(kept or ()), raster.degenerate)
        if kept is not None:
            raster_cache.store(key(), layout, raster_cache.layout_shape(uv, *size))
    return layout.degenerate, writes - (int(np.count_nonzero(filled)) - covered_before)


def reports(results: list[ImageResult], options: ImageOptions) -> list[Report]:
    lines: list[Report] = [("WARNING", note) for note in dict.fromkeys(n for r in results for n in r.notes)]
    lines += [("INFO", r.created) for r in results if r.created]
    first = [r for r in results if r.output == results[0].output]  # one image per group of objects
    lines += [("INFO", f"'{r.image}': {describe_fallback(*r.fallback, options.fast_phong_tolerance)}")
              for r in first if r.fallback]
    lines += [("INFO", f"'{r.image}' in 8 bits: {describe_byte_cost(*r.byte_cost)}") for r in results if r.byte_cost]
    lines += [
        ("WARNING", f"'{r.image}': skipped {plural(r.degenerate, 'triangle')} with no area in the UV map")
        for r in first
        if r.degenerate
    ]
    lines += [
        ("WARNING", f"'{r.image}': {plural(r.overlapped, 'texel')} covered by more than one triangle (overlapping "
                    "UVs, e.g. a Mirror or Array modifier): each shows the last triangle shaded")
        for r in first
        if r.overlapped
    ]
    lines += [
        ("INFO", f"'{r.image}': {plural(len(r.tiles), 'UDIM tile')} baked ({', '.join(map(str, r.tiles))})"
                 + (f"; {plural(len(r.kept_tiles), 'tile')} kept as they were ({', '.join(map(str, r.kept_tiles))})"
                    if r.kept_tiles else ""))
        for r in results
        if r.tiles
    ]
    seconds = results[0].bake_seconds or sum(r.seconds for r in first)  # the bake's wall time, or (none) its stages
    covered = sum(r.covered for r in first)
    saved = [r.filepath for r in results if r.filepath]
    first = results[0]
    lines.append((
        "INFO",
        f"Baked {MODELS[options.model].label}{describe_terms(options)}{describe_rays(options)} into {plural(len(results), 'image')} "
        f"('{first.image}'"
        f"{', …' if len(results) > 1 else ''}) at {first.width}×{first.height}{' a tile' if first.tiles else ''}: "
        f"{plural(covered, 'texel')} covered, margin {options.margin} px, {seconds:.2f} s"
        + (f"; saved {', '.join(saved)} (undo leaves the file{'s' if len(saved) > 1 else ''} on disk)" if saved else ""),
    ))
    return lines


TARGET = Target(
    "IMAGE", "Image Texture", "Bake into an image texture through the UV map, texel by texel",
    ImageOptions, steps, reports,
)
