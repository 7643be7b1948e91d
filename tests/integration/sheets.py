"""The preview read back: its contact sheet by tile, and one object's pixel samples (a helper
module the tests share)."""

import importlib

import bpy
import numpy as np


def sheet_tile(addon_module, index, count, width, height):
    """Tile ``index`` of the preview image (of ``count`` tiles), (height, width, 4), rows from the bottom."""
    sheet = importlib.import_module(addon_module.__name__ + ".addon.targets.sheet")
    image = bpy.data.images["Shading Models Preview"]
    pixels = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(image.size[1], image.size[0], 4)
    assert image.alpha_mode == "PREMUL", "the sheet is stored premultiplied (it survives packing so)"
    alpha = pixels[..., 3:]
    pixels[..., :3] = np.divide(pixels[..., :3], alpha, out=np.zeros_like(pixels[..., :3]), where=alpha > 0)
    columns = min(count, 4)
    row, column = divmod(index, columns)
    top = row * (height + sheet.LABEL + sheet.GAP) + sheet.LABEL  # counted from the sheet's top
    x = column * (width + sheet.BAR + sheet.GAP)
    total = pixels.shape[0]
    return pixels[total - top - height : total - top, x : x + width]


def tile_size(width):
    render = bpy.context.scene.render
    aspect = render.resolution_y * render.pixel_aspect_y / (render.resolution_x * render.pixel_aspect_x)
    return width, max(round(width * aspect), 1)


def object_view(addon_module, obj, inputs, cam, options):
    """``obj``'s surface and its samples at ``cam``'s pixel centres: the preview's first steps."""
    preview = importlib.import_module(addon_module.__name__ + ".addon.targets.preview")
    surface = importlib.import_module(addon_module.__name__ + ".addon.surface")
    screen = importlib.import_module(addon_module.__name__ + ".addon.shading.screen")
    prepared = surface.prepare_surface(obj, inputs, options, triangles=True)
    return preview.ObjectView(prepared, screen.rasterize(cam, preview.world_triangles(prepared)))
