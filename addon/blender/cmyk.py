"""Separated CMYK TIFFs: (H, W, 4) linear RGBA pixels written as 8-bit inks C, M, Y, K.

Paper first: every pixel is composited over white paper (:func:`over_white`, straight
alpha, in linear light: ``RGB·α + (1 − α)``), so a transparent pixel prints no ink and a
half-transparent one prints the colour it shows over white; the file holds no alpha.
OpenImageIO then does the conversion (``tiff:ColorSpace`` = ``CMYK`` on a 3-channel RGB spec),
from the sRGB-encoded colour quantised to 8 bits here. OIIO's inks are
the naive formula of docs/theory.md, "Colour" (``color.rgb_to_cmyk``) of those 8-bit values, rounded to nearest
(measured on all 2²⁴ of them, OIIO 3.0.9, 3.0.19, 3.1.16: within half a step; K exact).
Against the formula of the unquantised colour, K is within half a step and C, M, Y within
``0.5 + 1/m`` steps, ``m`` the quantised max(R, G, B): at most 2.5 (measured 2.23) where
``m`` ≥ ½, but unbounded near black, where the inks barely matter (they are scaled by 1 − K).

The file is written atomically like every other (:mod:`.atomic`); ``files.read_cmyk``
reads the inks back.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import files
from .atomic import write_image
from .oiio import open_image_io


def save_cmyk(pixels: ArrayLike, path: str | os.PathLike, *, overwrite: bool = True) -> Path:
    """Write (H, W, 4) linear RGBA pixels, bottom row first, as an 8-bit CMYK TIFF; return the Path.

    The inks are the naive CMYK (docs/theory.md, "Colour") of the colour composited over
    white paper (:func:`over_white`), sRGB-encoded and quantised to 8 bits, as OpenImageIO
    converts it on write: alpha 0 prints no ink, alpha 1 the colour itself.
    ``path`` must end in ``.tif`` or ``.tiff``. Errors as ``files.save_pixels``; an OSError
    also if OpenImageIO did not write four ink channels.
    """
    path = Path(path)
    if files.format_from_path(path) != "TIFF":
        raise ValueError(f"{path}: a CMYK file is a TIFF: use the extension .tif or .tiff, not {path.suffix!r}")
    data = np.ascontiguousarray(files.file_values(over_white(pixels), "TIFF", "8")[..., :3])
    return write_image(data, path, lambda oiio: _spec(oiio, data), overwrite, check=_check_inks)


def over_white(pixels: ArrayLike) -> np.ndarray:
    """(H, W, 4) linear RGBA over white paper: ``RGB·α + (1 − α)``, alpha 1 (a new array).

    Straight (unpremultiplied) alpha, as export gives it (Blender's float buffers hold the
    colour premultiplied: ``export.linear_pixels`` divides it out), composited in linear
    light as Blender composites; colour and alpha are clamped to [0, 1] first (NaN is 0),
    as the 8-bit file would clamp them. Alpha 0 gives white (no ink); alpha 1 keeps the colour.
    """
    rgba = np.asarray(pixels, dtype=np.float32)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        return rgba  # files.file_values says what is wrong with it
    paper = np.empty_like(rgba)
    for part in files.row_blocks(*rgba.shape[:2]):
        block = np.clip(np.nan_to_num(rgba[part], nan=0.0), 0.0, 1.0)
        alpha = block[..., 3:]
        paper[part, :, :3] = block[..., :3] * alpha + (1.0 - alpha)
        paper[part, :, 3] = 1.0
    return paper


def _spec(oiio, data: np.ndarray):
    """OpenImageIO converts a 3-channel RGB image written with this spec to 8-bit inks.
    No ``oiio:ColorSpace``: it would tag the inks as sRGB (Exif ColorSpace 1)."""
    height, width, channels = data.shape
    spec = oiio.ImageSpec(width, height, channels, "uint8")
    spec.attribute("tiff:ColorSpace", "CMYK")
    spec.attribute("compression", "zip")
    return spec


def _check_inks(temp: Path, final: Path) -> None:
    """An OpenImageIO that ignored ``tiff:ColorSpace`` would silently write RGB."""
    spec = files.raw_spec(temp)
    if not files.holds_cmyk(spec):
        version = open_image_io().VERSION_STRING
        raise OSError(f"cannot write {final} as CMYK: OpenImageIO {version} wrote {spec.nchannels} channels, not C, M, Y, K")
