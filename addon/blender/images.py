"""The image target's side of the bridge: triangles and UVs in, image pixels out."""

from __future__ import annotations

import os
from pathlib import Path

import bpy
import numpy as np

from ..errors import BakeError
from ..shading.color import srgb_encode
from . import files

LINEAR = "Linear Rec.709"  # Blender's name for linear sRGB primaries (4.5 and 5.x)
SRGB = "sRGB"


def triangles(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Blender's loop triangles: (T, 3) corner indices and (T,) face of each.

    Read into uint32 buffers, which bpy fills far faster than int32 ones for these
    properties (0.07 against 6.2 ms for 65k triangles' corners, bpy 5.0.1).
    """
    mesh.calc_loop_triangles()
    count = len(mesh.loop_triangles)
    corners = np.empty(count * 3, np.uint32)
    faces = np.empty(count, np.uint32)
    mesh.loop_triangles.foreach_get("loops", corners)
    mesh.loop_triangles.foreach_get("polygon_index", faces)
    return corners.astype(np.int64).reshape(count, 3), faces.astype(np.int64)


def uv_map_name(mesh, requested: str) -> str:
    """The UV map to bake through: the requested one, else the active render UV map."""
    if requested:
        if requested not in mesh.uv_layers:
            raise BakeError(f"'{mesh.name}' has no UV map '{requested}' (it has: {', '.join(mesh.uv_layers.keys()) or 'none'})")
        return requested
    for layer in mesh.uv_layers:
        if layer.active_render:
            return layer.name
    raise BakeError(f"'{mesh.name}' has no UV map: unwrap it (UV → Unwrap) or bake to a colour attribute")


def corner_uvs(mesh, name: str) -> np.ndarray:
    """(L, 2) UV of every face corner."""
    buffer = np.empty(len(mesh.loops) * 2, np.float32)
    mesh.attributes[name].data.foreach_get("vector", buffer)
    return buffer.reshape(-1, 2).astype(np.float64)


def target_image(name: str, width: int, height: int, float_buffer: bool):
    """The image to bake into: created if missing, resized if its size differs.

    An existing image is otherwise overwritten in place, so materials using it keep
    working. Its colour space says how its pixels are stored: linear for float, sRGB
    for 8-bit.
    """
    image = bpy.data.images.get(name)
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=float_buffer)
    else:
        _check_reusable(image)
        if image.source == "FILE" and image.is_float != float_buffer:
            # A saved bake at the other depth: bake into memory again; saving re-links it.
            image.source = "GENERATED"
    # The colour space first: changing it makes Blender rebuild the buffer (a generated
    # image from its generated size, a file image from disk), which would undo a resize.
    # Assigning a colour space, even the one it has, drops the pixel buffer (rebuilding
    # it cost 120 ms at 4096², measured): only assign what differs.
    colour_space = LINEAR if float_buffer else SRGB
    if image.colorspace_settings.name != colour_space:
        image.colorspace_settings.name = colour_space
    if image.alpha_mode != "STRAIGHT":
        image.alpha_mode = "STRAIGHT"
    if image.source == "GENERATED":
        if image.use_generated_float != float_buffer:  # assigning it regenerates the pixels
            image.use_generated_float = float_buffer
        if tuple(image.size) != (width, height):
            image.generated_width, image.generated_height = width, height
    elif tuple(image.size) != (width, height):
        image.scale(width, height)
    return image


def _check_reusable(image) -> None:
    if image.library is not None:
        raise BakeError(f"The image '{image.name}' is linked from a library and cannot be written to")
    if image.source not in ("GENERATED", "FILE"):
        raise BakeError(f"The image '{image.name}' is a {image.source.lower()}, not a still image: choose another name")


def image_pixels(linear_rgba: np.ndarray, float_buffer: bool) -> np.ndarray:
    """What ``Image.pixels`` must hold: linear for float images, sRGB-encoded for 8-bit ones
    (Blender stores byte pixels as given, measured: 0.5 reads back as 128/255)."""
    if float_buffer:
        return linear_rgba
    encoded = linear_rgba.copy()
    encoded[:, :3] = srgb_encode(linear_rgba[:, :3])
    return encoded


def write_image(image, linear_rgba: np.ndarray, float_buffer: bool) -> None:
    """Fill the image with (W·H, 4) linear RGBA, rows from the bottom, in one foreach_set."""
    image.pixels.foreach_set(np.ascontiguousarray(image_pixels(linear_rgba, float_buffer), np.float32).ravel())
    image.update()


def save_image(image, pixels: np.ndarray, path: str, file_depth: str = "") -> str:
    """Save (H, W, 4) linear pixels through OpenImageIO and point ``image`` at the file.

    ``path`` may be Blender-relative (``//``); the image keeps it as given. Afterwards the
    image is a file image: Blender reads it back from disk, with the colour space of what
    was written (linear for float files, sRGB for 8- and 16-bit ones).
    """
    check_output(path, file_depth)
    absolute = Path(bpy.path.abspath(path))
    file_format = files.format_from_path(absolute)
    depth = file_depth or files.depth_choices(file_format)[0]
    files.save_pixels(pixels, absolute, file_format, depth)
    image.filepath_raw = path
    image.source = "FILE"
    image.reload()
    image.colorspace_settings.name = SRGB if files.is_encoded(file_format, depth) else LINEAR
    return str(absolute)


def check_output(path: str, file_depth: str = "") -> None:
    """Fail before any baking when ``path`` cannot be written as asked (``file_depth``
    empty: the format's default)."""
    absolute = Path(bpy.path.abspath(path))
    try:
        file_format = files.format_from_path(absolute)
    except ValueError as error:
        raise BakeError(str(error)) from None
    depth = file_depth or files.depth_choices(file_format)[0]
    if depth not in files.depth_choices(file_format):
        raise BakeError(f"{file_format} files cannot be {depth}: choose one of {', '.join(files.depth_choices(file_format))}")
    folder = absolute.parent
    if absolute.is_dir():
        raise BakeError(f"{absolute} is a folder, not a file")
    if not folder.is_dir():
        raise BakeError(f"Cannot save {absolute}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise BakeError(f"Cannot save {absolute}: the folder {folder} is not writable")
