"""``shading_models.export_image``: write an image datablock to EXR, PNG, TIFF or CMYK TIFF.

The pixels go through ``addon/blender/files.py`` and ``cmyk.py`` (OpenImageIO, atomic
writes), never through ``Image.save()``, so the datablock is left exactly as it was: same
pixels, file path, source and colour space. The formats' extensions, depths and names
are files.py's; this module only maps its format choices onto them.
"""

from __future__ import annotations

import os
from pathlib import Path

import bpy
import numpy as np
from bpy.props import EnumProperty, StringProperty

from ..addon import properties
from ..addon.blender import files, paths
from ..addon.blender.cmyk import save_cmyk
from ..addon.errors import BakeError
from ..addon.targets import memory

# Export format → the file format it writes, at that format's default depth (files.py
# holds the extensions, depths and names); TIFF_CMYK writes separated inks (cmyk.py).
FILE_FORMATS = {"EXR": "OPEN_EXR", "PNG": "PNG", "TIFF": "TIFF", "TIFF_CMYK": "TIFF"}
CMYK = "TIFF_CMYK"
CMYK_DESCRIPTION = (
    "8-bit separated CMYK inks of the sRGB colour the screen shows (naive formula, no ICC profile); alpha dropped"
)


def file_format_and_depth(export_format: str) -> tuple[str, str]:
    file_format = FILE_FORMATS[export_format]
    return file_format, files.depth_choices(file_format)[0]


def holds(export_format: str) -> str:
    """What a file of this export format holds: ``linear half float``, ``CMYK 8-bit, no alpha``."""
    return "CMYK 8-bit, no alpha" if export_format == CMYK else files.describe(*file_format_and_depth(export_format))


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


FORMAT_ITEMS = [
    (name, f"{files.label(file_format)} (CMYK)", CMYK_DESCRIPTION) if name == CMYK
    else (name, files.label(file_format), _sentence(f"{holds(name)}, with alpha"))
    for name, file_format in FILE_FORMATS.items()
]


class ExportError(Exception):
    """What the operator reports as an error; nothing was written."""


def check_extension(path: str, export_format: str) -> None:
    """The extension must fit the format (OpenImageIO picks its writer by extension)."""
    suffix = Path(path).suffix.lower()
    allowed = files.extensions(FILE_FORMATS[export_format])
    if suffix not in allowed:
        raise ExportError(
            f"{path}: the extension {suffix or '(none)'!r} does not fit {export_format}: use {' or '.join(allowed)}"
        )


def with_extension(path: str, export_format: str) -> str:
    """``path`` with the format's extension: kept if it fits, replacing another image
    extension, else appended (as Blender's export file browsers do)."""
    if not path or path.endswith(("/", "\\")):
        return path
    stem, suffix = os.path.splitext(path)
    fitting = files.extensions(FILE_FORMATS[export_format])
    if suffix.lower() in fitting:
        return path
    try:
        files.format_from_path(path)
        path = stem  # another image format's extension: replaced
    except ValueError:
        pass  # not an image extension (or none): kept
    return path + fitting[0]


def absolute_path(filepath: str) -> Path:
    """``filepath`` with ``//`` resolved against the .blend file's folder."""
    if not filepath:
        raise ExportError("Name a file to export to (filepath)")
    # {blend} is filled in as a bake fills it; {object} and {model} have nothing to stand for
    # in an export of one image: refused, rather than written as a file named "{object}.png".
    inapplicable = [p for p in ("{object}", "{model}") if p in filepath]
    if inapplicable:
        raise ExportError(f"{filepath}: {' and '.join(inapplicable)} name what a bake made; an export writes one "
                          "image: name its file")
    return paths.absolute(paths.fill(filepath, {"blend": paths.blend_name()}))


def context_image(context):
    """The image shown in the active Image Editor, else None."""
    space = getattr(context, "space_data", None)
    if space is not None and space.type == "IMAGE_EDITOR":
        return space.image
    return None


def find_image(name: str, context):
    if not name:
        image = context_image(context)
        if image is None:
            raise ExportError("Name an image to export (image), or run this from an Image Editor showing one")
        return image
    image = bpy.data.images.get(name)
    if image is None:
        names = ", ".join(sorted(f"'{i.name}'" for i in bpy.data.images)) or "none"
        raise ExportError(f"There is no image named '{name}' (images: {names})")
    return image


def check_one_tile(image) -> None:
    """Export writes one image, and ``Image.pixels`` holds tile 1001 only: a tiled image
    would lose its other tiles without a word."""
    if image.source == "TILED" and len(image.tiles) > 1:
        numbers = ", ".join(str(t.number) for t in image.tiles)
        raise ExportError(
            f"The image '{image.name}' is tiled (UDIM tiles {numbers}): export writes one image and would keep tile "
            "1001 only. Bake with UDIM and a file path holding <UDIM> to write a file per tile"
        )


def linear_pixels(image) -> np.ndarray:
    """(H, W, 4) linear RGBA, bottom row first, from the image's pixels, which are linear
    in float images and hold the 8-bit colour as stored (sRGB-encoded) in byte images."""
    width, height = image.size
    channels = image.channels
    count = width * height * channels
    if count == 0 or len(image.pixels) != count:
        reason = "its file could not be loaded" if image.source == "FILE" else "it holds no pixel data"
        raise ExportError(f"The image '{image.name}' has no pixels to export ({reason})")
    buffer = np.empty(count, np.float32)
    image.pixels.foreach_get(buffer)
    values = buffer.reshape(height, width, channels)
    space = image.colorspace_settings
    if image.is_float and space.is_data:
        raise ExportError(
            f"The float image '{image.name}' holds data ('{space.name}'), not colour: export writes colour (EXR "
            "linear, PNG and TIFF sRGB-encoded, CMYK for print); set a colour space (Image → Colour Space) or save it "
            "with Image → Save As"
        )
    if image.is_float:
        return _straight(files.decode(values), image.alpha_mode)
    if space.name.lower().startswith("linear") and not space.is_data:
        return files.decode(values)
    if space.name == "sRGB":
        # Decoded from the bytes as stored (k/255 exactly), so PNG, TIFF and CMYK files
        # get the very same bytes back.
        return files.decode(values, "8")
    raise ExportError(
        f"The 8-bit image '{image.name}' is in the colour space '{space.name}': export reads 8-bit images "
        "as sRGB or linear; set its colour space (Image → Colour Space) to one of those"
    )


def _straight(rgba: np.ndarray, alpha_mode: str) -> np.ndarray:
    """Straight colour from a float image's pixels, which Blender holds premultiplied by
    alpha (a 16-bit PNG's (204, 51, 25, α 128) exported as (149, 35, 16) before this; the
    preview sheet, written premultiplied, likewise) but where alpha is a channel of its own
    (Channel Packed) or unused (None). Where alpha is 0 the colour stays 0."""
    if alpha_mode in ("CHANNEL_PACKED", "NONE"):
        return rgba
    alpha = rgba[..., 3:4]
    np.divide(rgba[..., :3], alpha, out=rgba[..., :3], where=alpha > 0.0)
    return rgba


class SHADING_MODELS_OT_export_image(bpy.types.Operator):
    """Write an image to a file: OpenEXR (linear), PNG or TIFF (8-bit sRGB), or a CMYK TIFF for print"""

    bl_idname = "shading_models.export_image"
    bl_label = "Export Image"
    # No UNDO: export changes no data, so an undo step would undo nothing (the file stays).
    bl_options = {"REGISTER"}

    image: StringProperty(
        name="Image", description="Image to export; empty uses the image shown in the active Image Editor",
        default="", search=lambda self, context, edit_text: sorted(i.name for i in bpy.data.images),
    )
    filepath: properties.file_property(
        "File to write (.exr, .png, .tif or .tiff, to fit the format; '//' is relative to the .blend); "
        "an existing file is replaced"
    )
    format: EnumProperty(name="Format", description="File format and colour model", items=FORMAT_ITEMS, default="PNG")
    filter_glob: StringProperty(default="*.exr;*.png;*.tif;*.tiff", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        if not bpy.data.images:
            cls.poll_message_set("The file has no images")
            return False
        return True

    def invoke(self, context, event):
        """Without a file path, open the file browser, proposing the image's name."""
        if self.filepath:
            return self.execute(context)
        image = bpy.data.images.get(self.image) if self.image else context_image(context)
        stem = bpy.path.clean_name(image.name) if image is not None else "image"
        self.filepath = with_extension(("//" if bpy.data.filepath else "") + stem, self.format)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def check(self, context):
        """In the file browser: keep the extension in step with the chosen format."""
        fixed = with_extension(self.filepath, self.format)
        if fixed == self.filepath:
            return False
        self.filepath = fixed
        return True

    def execute(self, context):
        try:
            image = find_image(self.image, context)
            check_one_tile(image)
            memory.check(
                memory.export_bytes(image.size[0] * image.size[1]), f"Exporting '{image.name}'", "export a smaller image"
            )
            path = absolute_path(self.filepath)
            check_extension(str(path), self.format)
            paths.missing_folder(path)
            pixels = linear_pixels(image)
            created = paths.make_folder(path)
            if self.format == CMYK:
                save_cmyk(pixels, path)
            else:
                files.save_pixels(pixels, path, *file_format_and_depth(self.format))
        except (BakeError, ExportError, OSError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        if created:
            self.report({"INFO"}, created)
        width, height = image.size
        shown = f"{files.label(FILE_FORMATS[self.format])} ({holds(self.format)})"
        self.report({"INFO"}, f"Exported '{image.name}' ({width}×{height}) as {shown} to {path}")
        return {"FINISHED"}
