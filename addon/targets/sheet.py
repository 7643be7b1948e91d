"""The preview's contact sheet: labelled tiles, and the extras drawn as heat maps.

Extras teach what the notes say in words: where Gouraud misses Phong's highlights, how
far fast Phong is from Phong, and the Mach bands (the jump of the intensity gradient
across edges, which the eye exaggerates).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..blender.labels import text_coverage
from ..shading.maps import heat, mach_bands


@dataclass(frozen=True)
class Extra:
    """A map the sheet can add: its title on the sheet, its name and description in the
    UI, and the models it is computed from."""

    title: str
    label: str
    description: str
    models: tuple[str, ...]


EXTRAS: dict[str, Extra] = {
    "DIFFERENCE": Extra(
        "|Phong − Gouraud|", "Phong − Gouraud",
        "Where Gouraud misses Phong's highlights: |Phong − Gouraud| as a heat map", ("PHONG", "GOURAUD"),
    ),
    "FAST_PHONG_ERROR": Extra(
        "|Fast Phong − Phong|", "Fast Phong Error", "How far fast Phong is from Phong, as a heat map with its scale",
        ("FAST_PHONG", "PHONG"),
    ),
    "MACH_BANDS": Extra(
        "Mach bands (Gouraud)", "Mach Bands",
        "The jump of the intensity gradient across edges (|∇²I| of Gouraud), which the eye exaggerates", ("GOURAUD",),
    ),
}
LABEL, GAP, BAR = 36, 8, 64  # pixels: label strip, gap between tiles, colour bar column




def extra_map(extra: str, tiles: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A scalar map (H, W) and its coverage for one extra."""
    if extra == "MACH_BANDS":
        return mach_bands(tiles["GOURAUD"])
    first, second = (tiles[m] for m in EXTRAS[extra].models)
    alpha = np.minimum(first[..., 3], second[..., 3])
    return np.abs(first[..., :3] - second[..., :3]).max(axis=2) * alpha, alpha


# A heat map's scale: one number (the colour bar's top), a text, or, for a map scaled per
# object, each object's (name, top): the bar then runs from 0 to each object's own top.
Scale = float | str | tuple[tuple[str, float], ...]


def contact_sheet(shown: list[tuple[str, np.ndarray, Scale | None]], width: int, height: int) -> np.ndarray:
    """Tiles in a grid of up to four columns, each with its label above and, for heat
    maps, a colour bar to its right from 0 to the map's scale, labelled with its number
    (with a number for each object, and the object's name, when the map is scaled per
    object). Rows from the bottom."""
    columns = min(len(shown), 4)
    rows = -(-len(shown) // columns)
    cell_w, cell_h = width + BAR + GAP, height + LABEL + GAP
    sheet = np.zeros((rows * cell_h, columns * cell_w, 4), np.float32)  # built top row first
    for index, (label, tile, top) in enumerate(shown):
        r, c = divmod(index, columns)
        y, x = r * cell_h, c * cell_w
        _draw_text(sheet, label, x, y, width, LABEL, 22)
        sheet[y + LABEL : y + LABEL + height, x : x + width] = tile[::-1]
        if top is not None:
            _colour_bar(sheet, x + width + 6, y + LABEL, height, top)
    return np.ascontiguousarray(sheet[::-1])


def _draw_text(sheet, text: str, x: int, y: int, width: int, height: int, size: int, align: str = "CENTER") -> None:
    coverage = text_coverage(text, width, height, size, align)
    if coverage is None:
        return
    region = sheet[y : y + height, x : x + width]
    ink = coverage[::-1, :, None]
    region[..., :3] = region[..., :3] * (1 - ink) + 0.05 * ink
    region[..., 3:] = np.maximum(region[..., 3:], ink)


LEGEND_LINE, LEGEND_SIZE = 14, 11  # pixels: a line of the per-object legend, its font size


def _colour_bar(sheet, x: int, y: int, height: int, top: Scale) -> None:
    """The colour bar in the column right of a heat map, from ``0`` at the bottom to its
    top. Per object, the tops are listed above the bar, each object's name over its
    ``≥top``; when they would take more than half the tile's height, the bar says "≥top"
    and the report alone lists them."""
    bar_w, text_h = 12, 18
    legend = []
    if isinstance(top, tuple):
        lines = [line for name, value in top for line in (name, f"≥{value:.3g}")]
        if len(lines) * LEGEND_LINE <= height // 2:
            legend, top = lines, ""
        else:
            top = "≥top"
    start = y + text_h + len(legend) * LEGEND_LINE
    span = y + height - text_h - start
    gradient = heat(np.linspace(1.0, 0.0, span))[:, None, :]
    sheet[start : start + span, x : x + bar_w, :3] = gradient
    sheet[start : start + span, x : x + bar_w, 3] = 1.0
    if legend:
        _draw_text(sheet, "tops:", x - 4, y, BAR - 6, text_h, 13, align="LEFT")
    else:
        _draw_text(sheet, top if isinstance(top, str) else f"≥{top:.3g}", x - 4, y, BAR - 6, text_h, 13, align="LEFT")
    for index, line in enumerate(legend):
        _draw_text(sheet, line, x - 4, y + text_h + index * LEGEND_LINE, BAR - 6, LEGEND_LINE, LEGEND_SIZE, align="LEFT")
    _draw_text(sheet, "0", x - 4, y + height - text_h, BAR - 6, text_h, 13, align="LEFT")
