"""Separated CMYK TIFFs: (H, W, 4) linear RGBA pixels written as 8-bit inks C, M, Y, K.

OpenImageIO does the conversion (``tiff:ColorSpace`` = ``CMYK`` on a 3-channel RGB spec),
from the sRGB-encoded colour quantised to 8 bits here; alpha is dropped. OIIO's inks are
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

    The inks are the naive CMYK (docs/theory.md, "Colour") of the sRGB-encoded colour, clamped
    to [0, 1] and quantised to 8 bits, as OpenImageIO converts it on write; alpha is dropped.
    ``path`` must end in ``.tif`` or ``.tiff``. Errors as ``files.save_pixels``; an OSError
    also if OpenImageIO did not write four ink channels.
    """
    path = Path(path)
    if files.format_from_path(path) != "TIFF":
        raise ValueError(f"{path}: a CMYK file is a TIFF: use the extension .tif or .tiff, not {path.suffix!r}")
    data = np.ascontiguousarray(files.file_values(pixels, "TIFF", "8")[..., :3])
    return write_image(data, path, lambda oiio: _spec(oiio, data), overwrite, check=_check_inks)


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
