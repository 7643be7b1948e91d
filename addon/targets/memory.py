"""How much memory a bake will take at its peak, checked before anything is allocated.

Bytes per texel (or preview pixel) of what each step holds at once, counted from the code
and fitted to peaks measured by ``make bench`` (``bench/estimates.py``: each case in a
fresh process, VmHWM above the baseline, at 2048² and 4096²; bpy 5.0.1):

- held by every image of the bake at once (all are shaded before any is written): our
  float32 RGBA and its coverage mask (17), and Blender's pixels
  (16 for a float image, 4 for 8-bit) — for an existing image of the bake's size those are
  in the baseline already (one the bake resizes gets them anew, as a new image does), and the copy kept to put it back on failure (16) is held instead, but for the
  last image of a bake that saves no file (nothing can fail after it is written);
- then, one image at a time, the larger of the sRGB-encoded float32 copy an 8-bit image
  is written from (16) and the file's buffer while it is saved (EXR 12, with 80 MiB of
  OpenImageIO's own; 16-bit PNG or TIFF 12; 8-bit 4);
- fixed: a chunk's shading temporaries and the sRGB blocks' float64 temporaries, 56 MiB
  for each thread (each shades a chunk of its own; larger pieces of Phong's samples took
  2048² peaks up by 8–41 MiB, while the raster's pieces, which hold no plan of every row,
  took 4096² peaks down by 14–82 MiB, 3 bytes a texel: bench/README.md); and
  when a file is saved, the memory the shading freed that the process keeps
  (``shading.heap``, up to 32 MiB), under the file's buffers (a 16-bit PNG at 2048²: 465
  MiB against 413 unsettled);
- the raster cache's copy of each object's layout (40 a covered texel: texel and triangle
  indices and weights), where it fits the cache's bound: it is kept while the bake runs, to
  serve the next. A layout that cannot fit (the bench sphere at 4096²: 670 MB) is not kept
  at all (``image.shade_tile`` judges it from the UV area before rastering, and the plan
  counts it the same way, ``face_uv_area``): that took a 4096² float bake's peak from 850
  to 576 MiB, and one into an existing 8-bit image from 1244 to 849.

The sum is rounded up by 5 %: the same case's peak varies by about that from run to run.
Measured (issue #24, 2 cores, shared; after the raster's pieces): 1.00–1.14 of the peak at
2048², 1.12–1.24 at 4096² (the same case's 2048² peak moved by up to 29 MiB between runs).

A colour-attribute bake, per object while it is lit, depends on the domain it writes (the
attribute target says which it surely is before it reads the mesh): on the POINT domain
(a smooth model with face-averaged normals, one material, no image texture) 72 bytes a
vertex (positions, normals, colours, staging) and 24 a corner (the corner arrays); else 58
a corner (each corner's position, normal, lighting, colour and staging). Split terms hold
16 more a value per further output until all are written. Fixed: 4 MiB on the POINT
domain, 26 MiB on the CORNER domain, and 16 MiB for each thread past the first. Fitted on
displaced quad grids of 263k and 1.05M vertices (Gouraud, POINT: 60 and 182 MiB; Flat,
CORNER: 97 and 262 MiB; 4 corners a vertex): the estimate is 1.08–1.10 of the peak.

The preview, per pixel of one tile: 65 for the pixel samples, depth test and sheet, 8 for
each object's coverage count, 75 for each model shaded (its float64 sum of the
antialiasing samples, its tile and the shading), 80 for each extra (map, heat, tile);
64 MiB fixed and 56 MiB for each thread past the first (fitted at 1024 and 2048 pixels wide:
257 and 866 MiB with four models, 422 and 1275 with three extras too; four models at 2048
pixels peaked at 279, 321, 279 and 346 MiB in four runs after the raster's pieces).
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import BakeError
from ..shading import heap, parallel, raster_cache, rays
from ..shading.visibility import KEPT_BYTES

LIMIT = 8 << 30  # working memory a bake may plan for, whatever the machine has
FIXED = 40 << 20
# A thread's chunk of the shading (image bakes and the preview): a raster chunk's samples and
# Phong's pieces of 2^16 samples (9 MB of gathered corners, the equation's temporaries).
SHADING_FIXED = 56 << 20
HEADROOM = 1.05
# Colour attributes, fitted on the bench's displaced quad grids of 263k and 1.05M vertices
# (4 corners a vertex; make bench, estimates.py): on the POINT domain (Gouraud) 61 and 182
# MiB, on the CORNER domain (Flat) 97 and 262 MiB, 2 threads.
ATTRIBUTE_FIXED = 26 << 20  # a value per corner: the corner arrays' own set-up
POINT_FIXED = 4 << 20
ATTRIBUTE_THREAD = 16 << 20
CORNER_BYTES = 58  # a corner, CORNER domain: its position, normal, lighting, colour and staging
POINT_VERTEX, POINT_CORNER = 72, 24  # POINT domain: a vertex's arrays and colour; a corner's indices
# The surfaces, textures and shaders of the objects shown: 48 MiB since bakes settle the heap
# (32 before; four models at 2048² peaked at 292–298 MiB in three runs against 296), 64 since
# the raster's pieces (279–346 MiB in four runs, against 330 with 48).
PREVIEW_FIXED = 64 << 20
PREVIEW_PIXEL, PREVIEW_MODEL, PREVIEW_EXTRA = 65, 75, 80  # bytes per pixel of one tile
EXR_FIXED = 80 << 20


def triangle_texels(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """(T,) texels each UV triangle of ``uv`` (T, 3, 2) covers, about: its area in texels.
    A coordinate at a time (the (T, 2, 2) edges' short inner loops took 6.5 ms against 0.9 at
    the bench sphere's 195,840 triangles)."""
    u, v = uv[:, :, 0], uv[:, :, 1]
    twice = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0])
    twice -= (v[:, 1] - v[:, 0]) * (u[:, 2] - u[:, 0])
    np.abs(twice, out=twice)
    twice *= 0.5 * (width * height)
    return twice


def covered_texels(uv: np.ndarray, width: int, height: int) -> int:
    """Texels the UV triangles ``uv`` cover, about (their area, at most the image's)."""
    return covered_of(triangle_texels(uv, width, height), width, height)


def covered_of(texels: np.ndarray, width: int, height: int) -> int:
    """:func:`covered_texels` of triangles whose :func:`triangle_texels` are ``texels``."""
    return int(min(float(texels.sum()), width * height))


def face_uv_area(uv: np.ndarray, face_starts: np.ndarray) -> float:
    """The UV area of a mesh's faces (shoelace over each face's corners; ``uv`` (L, 2) per
    corner, ``face_starts`` each face's first corner): what its triangles cover, without
    triangulating."""
    if not len(face_starts):
        return 0.0
    starts = np.asarray(face_starts, np.int64)
    following = np.arange(1, len(uv) + 1)
    following[np.append(starts[1:], len(uv)) - 1] = starts  # each face's last corner wraps to its first
    u, v = uv[:, 0], uv[:, 1]
    twice = np.add.reduceat(u * v[following] - u[following] * v, starts)
    return float(0.5 * np.abs(twice).sum())


def layout_bytes(covered: list[int]) -> int:
    """What the raster cache holds while a bake runs: each layout (``covered`` texels each)
    that fits in it (image.shade_tile keeps only those), at most its bound."""
    fits = [raster_cache.LAYOUT_TEXEL_BYTES * c for c in covered]
    return min(sum(b for b in fits if b <= raster_cache.MAX_BYTES), raster_cache.MAX_BYTES)


def held_texel_bytes(float_buffer: bool, existing: bool, backed_up: bool = True) -> int:
    """Bytes per texel one image holds from its shading to the end of the bake (an existing
    image whose pixels are not ``backed_up``: nothing but ours)."""
    blender = 16 if float_buffer else 4
    return 17 + ((16 if backed_up else 0) if existing else blender)


def write_texel_bytes(float_buffer: bool, file_format: str | None, depth: str) -> int:
    """Bytes per texel while one image is written into Blender and, if asked, into its file."""
    encoded = 0 if float_buffer else 16
    if file_format is None:
        return encoded
    return max(encoded, 12 if file_format == "OPEN_EXR" or depth == "16" else 4)


def image_bake_bytes(texels: int, images: list[tuple[bool, bool]], files: list[tuple[str, str] | None],
                     covered: list[int] | None = None) -> int:
    """Peak of a bake of ``images`` ((float?, existing?) each) of ``texels`` each, the file
    of each image ((format, depth) or None) saved one after the other once all are shaded;
    ``covered``: the texels each rasterised layout covers (one per group of objects and
    tile; None: every texel of every image, the most there can be)."""
    files = list(files) + [None] * (len(images) - len(files))
    # The last image's pixels are not copied when no file is saved (images.commit_images).
    saving = any(f is not None for f in files)
    held = sum(held_texel_bytes(*image, backed_up=saving or k < len(images) - 1) for k, image in enumerate(images))
    writing = max(
        (write_texel_bytes(image[0], *(f or (None, ""))) for image, f in zip(images, files, strict=True)), default=0
    )
    exr = EXR_FIXED if any(f is not None and f[0] == "OPEN_EXR" for f in files) else 0
    kept = heap.RETAINED_BYTES if any(f is not None for f in files) else 0  # freed by the shading, kept, then the files
    # The raster cache keeps each layout it may serve again (up to its bound), and every
    # thread shades a chunk of its own.
    layout = layout_bytes([texels] * len(images) if covered is None else covered)
    chunks = parallel.worker_count() * SHADING_FIXED
    return int(HEADROOM * (chunks + exr + kept + layout + texels * (held + writing)))


def attribute_bake_bytes(meshes: list[tuple[int, int]], outputs: int = 1, per_vertex: bool = False) -> int:
    """Peak of a colour-attribute bake of ``meshes`` ((vertices, corners) each) into ``outputs``
    attributes each (split terms: one per term; each more adds its colours and staging).
    ``per_vertex``: every vertex will have one value (the POINT domain: a smooth model with
    the face-averaged normals, one material, no texture), else a value per corner."""
    if per_vertex:
        lighting = max((POINT_VERTEX * v + POINT_CORNER * c for v, c in meshes), default=0)
        held = sum(16 * v for v, _ in meshes) * (outputs - 1)
        fixed = POINT_FIXED
    else:
        lighting = max((CORNER_BYTES * c for _, c in meshes), default=0)
        held = sum(16 * c for _, c in meshes) * (outputs - 1)
        fixed = ATTRIBUTE_FIXED
    chunks = (parallel.worker_count() - 1) * ATTRIBUTE_THREAD  # each further thread's chunk of normals or lighting
    return int(HEADROOM * (fixed + chunks + lighting + held))


def export_bytes(texels: int) -> int:
    """Peak of exporting an image of ``texels``: its pixels read as float32, decoded and
    converted for the file, a block of rows at a time (34 bytes a texel, measured 32–36 at
    4096² for PNG, EXR, TIFF and CMYK TIFF, 32.5 at 8192²)."""
    return int(HEADROOM * (FIXED + 34 * texels))


def preview_bytes(pixels: int, models: int, extras: int, objects: int = 1) -> int:
    """Peak of a preview of ``objects`` whose tiles have ``pixels`` pixels each."""
    chunks = (parallel.worker_count() - 1) * SHADING_FIXED  # each further thread's chunk of samples
    per_pixel = PREVIEW_PIXEL + 8 * objects + PREVIEW_MODEL * models + PREVIEW_EXTRA * extras
    return int(HEADROOM * (PREVIEW_FIXED + chunks + pixels * per_pixel))


# The ray caster's arrays (shading/rays.py), bytes: the occluders' points, corners, planes,
# bounds and channel-major copies; each light's ray family, kept for the bake (a point
# light's boxes on the cube faces a triangle touches); the candidate pairs of the band each
# thread casts. Measured (make bench, bench/shadows.py, 100k-vertex grid and a box, 200k
# triangles): a Gouraud bake with shadows peaked 71 MiB above the baseline, with ambient
# occlusion (16 rays) 138 MiB.
OCCLUDER_TRIANGLE, OCCLUDER_POINT = 136, 48
FAMILY_TRIANGLE = 128


def ray_cast_bytes(triangles: int, points: int, lights: int, ao_families: int = 0) -> int:
    """Peak of the ray caster for a bake among ``triangles`` occluders (``points`` corners in
    all), with ``lights`` shadow families and ``ao_families`` ambient-occlusion ones kept
    (visibility.KEPT_BYTES bounds them)."""
    occluders = OCCLUDER_TRIANGLE * triangles + OCCLUDER_POINT * points
    families = FAMILY_TRIANGLE * triangles * lights + min(FAMILY_TRIANGLE * triangles * ao_families, KEPT_BYTES)
    bands = parallel.worker_count() * rays.BAND * rays.PAIR_BYTES
    return int(HEADROOM * (occluders + families + bands))


def check_rays(inputs, options) -> None:
    """Refuse a bake whose ray cast would not fit (after the scene's occluders are read)."""
    if not options.casts_rays:
        return
    occluders = inputs.scene_casters().occluders
    lights = len(inputs.lighting.lighting.lights) if options.shadows else 0
    directions = options.ao_samples if options.ambient_occlusion or "OCCLUSION" in options.outputs else 0
    check(ray_cast_bytes(len(occluders), len(occluders.points), lights, directions),
          f"Shadows and ambient occlusion among {len(occluders):,} triangles", "hide objects from rendering, or bake without rays")


def available() -> int:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not on every platform
        return LIMIT


def check(needed: int, what: str, remedy: str) -> None:
    """Refuse, before allocating, work whose peak would pass the limit or the free memory."""
    limit = min(LIMIT, available())
    if needed > limit:
        raise BakeError(
            f"{what} needs about {needed / 2**30:.1f} GiB of working memory, more than the "
            f"{limit / 2**30:.1f} GiB it may use: {remedy}"
        )
