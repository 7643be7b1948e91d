"""How much memory a bake will take at its peak, checked before anything is allocated.

The figures are bytes per texel (or preview pixel) of what each step holds at once,
counted from the code and checked against peaks measured by ``make bench``
(``bench/memory.py``: each case in a fresh process, VmHWM above the baseline; bpy 5.0.1):

- every image bake: our float32 RGBA (16) and coverage mask (1), for every image of the
  bake at once (all are shaded before any is written), plus Blender's pixels (16 for a
  float image, 4 for 8-bit, which also needs a float32 sRGB-encoded copy: 16);
- an existing image: the copy of its pixels kept to put back on failure (16);
- saving, one file at a time: EXR the flipped float copy (16) and OpenImageIO's half
  buffer (8); PNG or TIFF the integer copy (4 for 8-bit, 8 for 16-bit);
- fixed: a chunk's shading temporaries (``CANDIDATES`` × 200) and the sRGB blocks'
  float64 temporaries (``files.BLOCK_TEXELS`` × 100).

The preview, per pixel of one tile: 65 for the pixel samples, depth test and sheet, 35 for
each model shaded, 64 for each extra (its map, heat colours and tile).
"""

from __future__ import annotations

import os

from ..blender import files
from ..errors import BakeError
from ..shading.raster import CANDIDATES

LIMIT = 8 << 30  # working memory a bake may plan for, whatever the machine has
FIXED = CANDIDATES * 200 + files.BLOCK_TEXELS * 100


def image_texel_bytes(float_buffer: bool, existing: bool) -> int:
    """Bytes per texel one image holds until the bake ends (not counting its file)."""
    return 17 + (16 if float_buffer else 4 + 16) + (16 if existing else 0)


def file_texel_bytes(file_format: str, depth: str) -> int:
    """Bytes per texel while one image's file is written."""
    if file_format == "EXR":
        return 16 + (8 if depth == "HALF" else 0)
    return 8 if depth == "16" else 4


def image_bake_bytes(texels: int, images: list[tuple[bool, bool]], files_: list[tuple[str, str]]) -> int:
    """Peak of a bake of ``images`` (float?, existing?) of ``texels`` each, saving ``files_``
    (format, depth) one after the other once all are written."""
    held = sum(image_texel_bytes(*image) for image in images)
    saving = max((file_texel_bytes(*f) for f in files_), default=0)
    return FIXED + texels * (held + saving)


def preview_bytes(pixels: int, models: int, extras: int) -> int:
    """Peak of a preview whose tiles have ``pixels`` pixels each."""
    return FIXED + pixels * (65 + 35 * models + 64 * extras)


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
