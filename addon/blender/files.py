"""Image files: the formats (extensions, bit depths, colour encoding), and (H, W, 4) linear
RGBA pixels written to and read from them with OpenImageIO.

Pixels are in Blender's order, as ``Image.pixels`` stores them: row 0 is the *bottom*
row. Files store the top row first, so every write and read flips the rows.

Alpha is straight (unassociated): RGB and alpha are stored as given. OpenImageIO
assumes associated alpha and would otherwise divide PNG/TIFF colours by alpha on write
and multiply on read (measured, OIIO 3.0 and 3.1), ruining colours where alpha < 1.

Colour: EXR and float TIFF hold linear values; PNG and 8/16-bit TIFF hold the
sRGB-encoded colour (clamped to [0, 1]; alpha not encoded), as Blender stores byte
images. Writes are atomic (:mod:`.atomic`); separated CMYK TIFFs are written by
:mod:`.cmyk` and read here (:func:`read_cmyk`).

``//`` Blender-relative paths are the caller's business (``bpy.path.abspath``).
Only OpenImageIO comes from Blender here (through :func:`open_image_io`), so the
logic stays testable.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..shading.color import srgb_decode, srgb_encode
from .atomic import write_image
from .oiio import open_image_io


class _Format(NamedTuple):
    label: str  # the name people know it by
    extensions: tuple[str, ...]  # the first is the one to add to a path
    depths: tuple[str, ...]  # the first is the default


_TABLE = {
    "OPEN_EXR": _Format("OpenEXR", (".exr",), ("HALF", "FLOAT")),
    "PNG": _Format("PNG", (".png",), ("8", "16")),
    "TIFF": _Format("TIFF", (".tif", ".tiff"), ("8", "16", "FLOAT")),
}
FORMATS = tuple(_TABLE)
_EXTENSIONS = {extension: name for name, entry in _TABLE.items() for extension in entry.extensions}
FORMAT_EXTENSIONS = tuple(_EXTENSIONS)  # every extension a file of the add-on may end in
_OIIO_TYPES = {"HALF": "half", "FLOAT": "float", "8": "uint8", "16": "uint16"}
_INTEGER_TYPES = {"8": np.uint8, "16": np.uint16}
_DEPTH_WORDS = {"HALF": "half float", "FLOAT": "32-bit float", "8": "8-bit", "16": "16-bit"}

# Names OpenImageIO 3.0 accepts and stores; 3.1 reports them back under its canonical
# names (lin_rec709_scene, srgb_rec709_scene), which ColorConfig.equivalent() relates.
LINEAR = "lin_rec709"
SRGB = "sRGB"


# --- the formats ---------------------------------------------------------------------------


def _entry(file_format: str) -> _Format:
    try:
        return _TABLE[file_format]
    except KeyError:
        raise ValueError(f"unknown image format {file_format!r}; choose one of {', '.join(FORMATS)}") from None


def depth_choices(file_format: str) -> tuple[str, ...]:
    """The bit depths ``file_format`` can be written with; the first is the default."""
    return _entry(file_format).depths


def extensions(file_format: str) -> tuple[str, ...]:
    """The extensions of ``file_format``'s files, lower case; the first is the usual one."""
    return _entry(file_format).extensions


def label(file_format: str) -> str:
    """The name people know ``file_format`` by: ``OpenEXR``, ``PNG``, ``TIFF``."""
    return _entry(file_format).label


def describe(file_format: str, depth: str) -> str:
    """What a file of that format and depth holds: ``linear half float``, ``8-bit sRGB-encoded``."""
    words = _DEPTH_WORDS[depth]
    return f"{words} sRGB-encoded" if is_encoded(file_format, depth) else f"linear {words}"


def format_from_path(path: str | os.PathLike) -> str:
    """The format its extension names: ``.exr`` OPEN_EXR, ``.png`` PNG, ``.tif``/``.tiff`` TIFF."""
    suffix = Path(path).suffix.lower()
    try:
        return _EXTENSIONS[suffix]
    except KeyError:
        known = ", ".join(_EXTENSIONS)
        raise ValueError(f"{os.fspath(path)}: unknown image extension {suffix or '(none)'!r}; use {known}") from None


def is_encoded(file_format: str, depth: str) -> bool:
    """Whether that format and depth store sRGB-encoded colour (else linear)."""
    return depth in _INTEGER_TYPES and file_format in ("PNG", "TIFF")


# --- colour as files store it ------------------------------------------------------------


def srgb_encoded(values: np.ndarray, channels: int = 3) -> NDArray[np.float32]:
    """(N, C) float32 of (N, C) linear ``values``: the first ``channels`` sRGB-encoded (clamped
    to 0–1), the others as they are, a block of :data:`BLOCK_TEXELS` texels at a time (the
    float64 temporaries of a whole image would be ~100 bytes a texel)."""
    encoded = np.array(values, np.float32)
    for start in range(0, len(encoded), BLOCK_TEXELS):
        part = slice(start, start + BLOCK_TEXELS)
        encoded[part, :channels] = srgb_encode(values[part, :channels])
    return encoded


def file_values(pixels: ArrayLike, file_format: str, depth: str) -> np.ndarray:
    """(H, W, 4) linear RGBA, bottom row first → the array the file stores: top row first,
    sRGB-encoded and quantised (to nearest) where :func:`is_encoded`, else linear floats."""
    rows = _check_pixels(pixels)[::-1]
    if not is_encoded(file_format, depth):
        return np.ascontiguousarray(rows)  # linear floats as they are (OIIO rounds to half)
    dtype = _INTEGER_TYPES[depth]
    top = np.iinfo(dtype).max
    out = np.empty(rows.shape, dtype)
    for part in row_blocks(*rows.shape[:2]):  # float64 temporaries a block at a time
        # NaN would become an arbitrary integer: make it 0 first.
        clamped = np.clip(np.nan_to_num(rows[part], nan=0.0), 0.0, 1.0)
        # Quantised here, not by OIIO, so the rounding is ours and exact to half a step.
        out[part, :, :3] = np.round(srgb_encode(clamped[..., :3]) * top)
        out[part, :, 3] = np.round(clamped[..., 3].astype(np.float64) * top)
    return out


# Texels per block where colour is encoded or decoded: srgb_encode and srgb_decode work in
# float64 with several temporaries (~100 bytes a texel), so a block of 2^18 texels keeps them
# near 25 MiB whatever the image's size.
BLOCK_TEXELS = 1 << 18


def row_blocks(height: int, width: int):
    """Slices of rows holding about :data:`BLOCK_TEXELS` texels each."""
    step = max(BLOCK_TEXELS // max(width, 1), 1)
    for start in range(0, height, step):
        yield slice(start, start + step)


def decode(values: ArrayLike, encoded_depth: str | None = None) -> NDArray[np.float32]:
    """(H, W, C) stored values as floats (integers as fractions of their top value) → (H, W, 4)
    linear RGBA, rows as they come. Grey fills R, G and B; missing alpha is 1; extra
    channels are dropped.

    ``encoded_depth`` ``"8"`` or ``"16"``: the colour is sRGB-encoded at that depth; it is
    snapped to the depth's steps (k/255, k/65535: the integers as stored, whatever float
    rounding they went through) and decoded. ``None``: the values are linear. Alpha is
    linear either way.
    """
    data = np.asarray(values, np.float32)
    rgba = _to_rgba(data)
    if encoded_depth is not None:
        top = float(np.iinfo(_INTEGER_TYPES[encoded_depth]).max)
        for part in row_blocks(*rgba.shape[:2]):
            rgba[part, :, :3] = srgb_decode(np.round(rgba[part, :, :3] * top) / top)
    return rgba


def _to_rgba(data: NDArray[np.float32]) -> NDArray[np.float32]:
    height, width, channels = data.shape
    rgba = np.ones((height, width, 4), np.float32)
    if channels <= 2:
        rgba[..., :3] = data[..., :1]
        if channels == 2:
            rgba[..., 3] = data[..., 1]
    else:
        rgba[..., : min(channels, 4)] = data[..., :4]
    return rgba


# --- writing -----------------------------------------------------------------------------


def save_pixels(
    pixels: ArrayLike,
    path: str | os.PathLike,
    file_format: str | None = None,
    depth: str | int | None = None,
    *,
    overwrite: bool = True,
) -> Path:
    """Write (H, W, 4) linear RGBA pixels, bottom row first, to ``path``; return the Path.

    ``file_format`` defaults to the one the extension names and must agree with it;
    ``depth`` defaults to the format's first :func:`depth_choices`. Raises ValueError for
    bad arguments, FileExistsError when ``overwrite`` is False and the file exists, and
    OSError (naming the path or folder) when it cannot be written; then no file is left
    behind and an existing one is unchanged.
    """
    path = Path(path)
    file_format, depth = _check_options(path, file_format, depth)
    data = file_values(pixels, file_format, depth)
    return write_image(data, path, lambda oiio: _spec(oiio, data, file_format, depth), overwrite)


def _check_options(path: Path, file_format: str | None, depth: str | int | None) -> tuple[str, str]:
    """Validated (format, depth). The extension must name the format: OIIO picks its
    writer by extension, and a ``.png`` holding an EXR would fool every other program."""
    named = format_from_path(path)
    file_format = named if file_format is None else file_format
    choices = depth_choices(file_format)
    if file_format != named:
        raise ValueError(f"{path}: the extension {path.suffix!r} is for {named} files, not {file_format}")
    depth = choices[0] if depth is None else str(depth).upper()
    if depth not in choices:
        raise ValueError(f"{file_format} cannot be written with depth {depth!r}; choose one of {', '.join(choices)}")
    return file_format, depth


def _check_pixels(pixels: ArrayLike) -> NDArray[np.float32]:
    array = np.asarray(pixels, dtype=np.float32)
    if array.ndim != 3 or array.shape[2] != 4 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"pixels must be a non-empty (height, width, 4) RGBA array, not shape {array.shape}")
    return array


def _spec(oiio, data: np.ndarray, file_format: str, depth: str):
    height, width, channels = data.shape
    spec = oiio.ImageSpec(width, height, channels, _OIIO_TYPES[depth])
    spec.attribute("oiio:ColorSpace", SRGB if is_encoded(file_format, depth) else LINEAR)
    if file_format in ("OPEN_EXR", "TIFF"):
        spec.attribute("compression", "zip")
    if file_format in ("PNG", "TIFF"):
        spec.attribute("oiio:UnassociatedAlpha", 1)  # do not divide colours by alpha
    return spec


# --- reading -----------------------------------------------------------------------------


def read_pixels(path: str | os.PathLike) -> NDArray[np.float32]:
    """Read an image file as (H, W, 4) float32 linear RGBA, bottom row first.

    8/16-bit files are sRGB-decoded unless their metadata says they are linear; float
    files are taken as linear. Grey files fill R, G and B; files without alpha get 1.
    """
    oiio = open_image_io()
    # Alpha kept straight, as it was written.
    spec, data = _read(path, {"oiio:UnassociatedAlpha": 1}, "float")
    depth = {oiio.UINT8: "8", oiio.UINT16: "16"}.get(spec.format.basetype)
    encoded = depth is not None and not _is_linear(spec.get_string_attribute("oiio:ColorSpace"))
    return np.ascontiguousarray(decode(data, depth if encoded else None)[::-1])


def read_cmyk(path: str | os.PathLike) -> NDArray[np.float32]:
    """The inks of a CMYK TIFF as (H, W, 4) float32 C, M, Y, K in [0, 1], bottom row first.

    Read raw (``oiio:RawColor``), as stored, without OpenImageIO's conversion to RGB.
    ValueError if the file does not hold CMYK.
    """
    spec, data = _read(path, {"oiio:RawColor": 1})
    if not holds_cmyk(spec):
        raise ValueError(f"{os.fspath(path)} does not hold CMYK inks (channels: {', '.join(spec.channelnames)})")
    top = float(np.iinfo(data.dtype).max) if np.issubdtype(data.dtype, np.integer) else 1.0
    return np.ascontiguousarray((data.astype(np.float32) / np.float32(top))[::-1])


def raw_spec(path: str | os.PathLike):
    """The ImageSpec of a file as stored (``oiio:RawColor``: CMYK stays four ink channels)."""
    return _read(path, {"oiio:RawColor": 1}, header_only=True)[0]


def holds_cmyk(spec) -> bool:
    """Whether a file with this (raw) spec holds separated C, M, Y, K inks."""
    return spec.nchannels == 4 and spec.get_string_attribute("tiff:ColorSpace").upper() == "CMYK"


def _read(path: str | os.PathLike, config: dict, pixel_type=None, header_only: bool = False):
    """(spec, (H, W, C) array top row first, or None) read with the input ``config``
    attributes, as ``pixel_type`` (default: the file's own)."""
    oiio = open_image_io()
    settings = oiio.ImageSpec()
    for name, value in config.items():
        settings.attribute(name, value)
    image = oiio.ImageInput.open(os.fspath(path), settings)
    if image is None:
        raise OSError(f"cannot read {os.fspath(path)}: {oiio.geterror() or 'OpenImageIO gave no reason'}")
    try:
        spec = image.spec()
        if header_only:
            return spec, None
        data = image.read_image(spec.format if pixel_type is None else pixel_type)
        if data is None:
            raise OSError(f"cannot read {os.fspath(path)}: {image.geterror() or 'OpenImageIO gave no reason'}")
    finally:
        image.close()
    return spec, np.asarray(data).reshape(spec.height, spec.width, spec.nchannels)


@lru_cache(maxsize=32)
def _is_linear(color_space: str) -> bool:
    if not color_space:
        return False
    return bool(open_image_io().ColorConfig().equivalent(color_space, LINEAR))
