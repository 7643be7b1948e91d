"""How much memory a bake will take at its peak, checked before anything is allocated.

Bytes per texel (or preview pixel) of what each step holds at once, counted from the code
and fitted to peaks measured by ``make bench`` (``bench/estimates.py``: each case in a
fresh process, VmHWM above the baseline, at 2048² and 4096²; bpy 5.0.1):

- held by every image of the bake at once (all are shaded before any is written): our
  float32 RGBA, its coverage mask and the rasteriser's slack (20), and Blender's pixels
  (16 for a float image, 4 for 8-bit) — for an existing image those are in the baseline
  already, and the copy kept to put it back on failure (16) is held instead;
- then, one image at a time, the larger of the sRGB-encoded float32 copy an 8-bit image
  is written from (16) and the file's buffer while it is saved (EXR 12, with 80 MiB of
  OpenImageIO's own; 16-bit PNG or TIFF 12; 8-bit 4);
- fixed: a chunk's shading temporaries and the sRGB blocks' float64 temporaries (40 MiB),
  and as much again for each thread past the first (each shades a chunk of its own);
- the raster cache's copy of each image's layout (40 a texel, texel and triangle indices
  and weights), up to the cache's bound: it is kept while the bake runs, to serve the next.
  With the thread pool and the cache (this session) the peaks rose by 160–320 MiB at 2048²
  and 4096²; the estimate is now 1.11–1.22 of the peak at 2048² and 1.05–1.38 at 4096²
  (conservative there: a layout that outgrows the bound is dropped before the peak).

The sum is rounded up by 5 %: the same case's peak varies by about that from run to run.

A colour-attribute bake, per object while it is lit: 68 bytes a face corner (world
positions, the corner and face index arrays, face and vertex normals, the lighting, the
staged attribute, the threads' chunks); and the colours of every object, 16 a corner at
most, held until all are written; 16 MiB fixed, and as much for each thread past the
first. Fitted on displaced quad grids of 263k and 1.05M vertices (101–110 and 318–321 MiB
measured, 4 corners a vertex).

The preview, per pixel of one tile: 65 for the pixel samples, depth test and sheet, 8 for
each object's coverage count, 75 for each model shaded (its float64 sum of the
antialiasing samples, its tile and the shading), 72 for each extra (map, heat, tile);
60 MiB fixed and 40 MiB for each thread past the first.
"""

from __future__ import annotations

import os

from ..errors import BakeError
from ..shading import parallel, raster_cache

LIMIT = 8 << 30  # working memory a bake may plan for, whatever the machine has
FIXED = 40 << 20
HEADROOM = 1.05
ATTRIBUTE_FIXED = 16 << 20
PREVIEW_FIXED = 60 << 20  # the surfaces, textures and shaders of the objects shown
PREVIEW_PIXEL, PREVIEW_MODEL, PREVIEW_EXTRA = 65, 75, 72  # bytes per pixel of one tile
ATTRIBUTE_CORNER = 68  # bytes a face corner while an object is lit
EXR_FIXED = 80 << 20
LAYOUT_TEXEL = 40  # a cached raster layout: texel and triangle (int64) and 3 float64 weights


def held_texel_bytes(float_buffer: bool, existing: bool) -> int:
    """Bytes per texel one image holds from its shading to the end of the bake."""
    blender = 16 if float_buffer else 4
    return 20 + (16 if existing else blender)


def write_texel_bytes(float_buffer: bool, file_format: str | None, depth: str) -> int:
    """Bytes per texel while one image is written into Blender and, if asked, into its file."""
    encoded = 0 if float_buffer else 16
    if file_format is None:
        return encoded
    return max(encoded, 12 if file_format == "OPEN_EXR" or depth == "16" else 4)


def image_bake_bytes(texels: int, images: list[tuple[bool, bool]], files: list[tuple[str, str] | None]) -> int:
    """Peak of a bake of ``images`` ((float?, existing?) each) of ``texels`` each, the file
    of each image ((format, depth) or None) saved one after the other once all are shaded."""
    held = sum(held_texel_bytes(*image) for image in images)
    files = list(files) + [None] * (len(images) - len(files))
    writing = max(
        (write_texel_bytes(image[0], *(f or (None, ""))) for image, f in zip(images, files, strict=True)), default=0
    )
    exr = EXR_FIXED if any(f is not None and f[0] == "OPEN_EXR" for f in files) else 0
    # The raster cache keeps each layout it may serve again (up to its bound), and every
    # thread past the first shades a chunk of its own.
    layout = min(LAYOUT_TEXEL * texels * len(images), raster_cache.MAX_BYTES)
    chunks = (parallel.worker_count() - 1) * FIXED
    return int(HEADROOM * (FIXED + chunks + exr + layout + texels * (held + writing)))


def attribute_bake_bytes(meshes: list[tuple[int, int]], outputs: int = 1) -> int:
    """Peak of a colour-attribute bake of ``meshes`` ((vertices, corners) each) into ``outputs``
    attributes each (split terms: one per term; each more adds its colours and staging)."""
    lighting = max((ATTRIBUTE_CORNER * corners for _, corners in meshes), default=0)
    held = sum(16 * corners for _, corners in meshes) * outputs
    chunks = (parallel.worker_count() - 1) * ATTRIBUTE_FIXED  # each further thread's chunk of normals or lighting
    return int(HEADROOM * (ATTRIBUTE_FIXED + chunks + lighting + held))


def export_bytes(texels: int) -> int:
    """Peak of exporting an image of ``texels``: its pixels read as float32, decoded and
    converted for the file, a block of rows at a time (34 bytes a texel, measured 32–36 at
    4096² for PNG, EXR, TIFF and CMYK TIFF, 32.5 at 8192²)."""
    return int(HEADROOM * (FIXED + 34 * texels))


def preview_bytes(pixels: int, models: int, extras: int, objects: int = 1) -> int:
    """Peak of a preview of ``objects`` whose tiles have ``pixels`` pixels each."""
    chunks = (parallel.worker_count() - 1) * FIXED  # each further thread's chunk of samples
    per_pixel = PREVIEW_PIXEL + 8 * objects + PREVIEW_MODEL * models + PREVIEW_EXTRA * extras
    return int(HEADROOM * (PREVIEW_FIXED + chunks + pixels * per_pixel))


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
