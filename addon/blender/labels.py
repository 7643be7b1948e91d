"""Text for labels and colour bars, drawn by Blender's own font renderer (blf into an ImBuf).

OpenImageIO's ``render_text`` would be the other choice, but the OpenImageIO inside bpy
is built without FreeType (measured, bpy 4.5 and 5.0).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import blf
import bpy
import imbuf
import numpy as np

from .oiio import open_image_io

FONT = "Inter.woff2"
_fonts: dict[str, int] = {}


def _font_id() -> int:
    """Blender's Inter, loaded once; else font 0 (Blender's default font)."""
    if FONT not in _fonts:
        path = bpy.utils.system_resource("DATAFILES", path=f"fonts/{FONT}")
        font_id = blf.load(path) if path and Path(path).is_file() else -1
        _fonts[FONT] = font_id if font_id >= 0 else 0
    return _fonts[FONT]


def text_coverage(text: str, width: int, height: int, size: int = 26, align: str = "CENTER") -> np.ndarray | None:
    """(height, width) coverage in 0–1 of ``text`` in a strip, rows from the bottom;
    None when this Blender cannot draw into an ImBuf. Text wider than the strip is drawn
    smaller (down to 60 % of ``size``), and what is still too wide ends in "…" rather
    than being cut off at both sides (64-pixel tiles: "g − Phong|" for "|Gouraud − Phong|")."""
    if not hasattr(blf, "bind_imbuf"):
        return None
    font_id = _font_id()
    buffer = imbuf.new((width, height))
    with blf.bind_imbuf(font_id, buffer):
        blf.size(font_id, size)
        blf.color(font_id, 1.0, 1.0, 1.0, 1.0)
        text_width, _ = blf.dimensions(font_id, text)
        smallest = max(round(size * 0.6), 1)
        while text_width > width - 4 and size > smallest:
            size -= 1
            blf.size(font_id, size)
            text_width, _ = blf.dimensions(font_id, text)
        while text_width > width - 4 and len(text) > 1:
            text = text.rstrip("…")[:-1].rstrip() + "…"
            text_width, _ = blf.dimensions(font_id, text)
        _, cap_height = blf.dimensions(font_id, "H")
        x = round((width - text_width) / 2) if align == "CENTER" else 4
        blf.position(font_id, x, round((height - cap_height) / 2), 0)
        blf.draw_buffer(font_id, text)
    oiio = open_image_io()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "label.png"
        imbuf.write(buffer, filepath=str(path))
        return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[::-1, :, 3]
