"""A heat map scaled per object says each object's scale on the sheet, with the object's name.

(The issue: with several objects the colour bar read "≥top" and only the report had the
numbers, so a saved sheet of the demo's fast-Phong map showed nothing to read.)
"""

import numpy as np
import pytest

import scenes
from scenes import select_only


@pytest.fixture
def two_spheres():
    coarse = scenes.uv_sphere("Coarse", segments=8, rings=4, location=(-1.3, 0, 0))
    fine = scenes.uv_sphere("Fine", segments=32, rings=16, location=(1.3, 0, 0))
    scenes.sun((-0.4, -1.0, 0.5))
    scenes.camera((0, -8, 0), ortho=True)
    camera = scenes.bpy.context.scene.camera.data
    camera.ortho_scale = 6.0
    scenes.update()
    select_only(coarse, fine)
    return coarse, fine


def test_the_per_object_colour_bar_lists_each_objects_name_and_top(two_spheres, installed):
    targets, surface, sheet = installed("addon.targets"), installed("addon.surface"), installed("addon.targets.sheet")
    labels = installed("addon.blender.labels")
    context = scenes.bpy.context
    options = targets.preview.PreviewOptions(models=(), extras=("MACH_BANDS",), resolution=320, samples=1)
    result = targets.run(targets.preview.TARGET, surface.gather(context, list(two_spheres)), options)
    tops = result.scales["Mach bands (Gouraud)"]
    assert list(tops) == ["Coarse", "Fine"] and tops["Coarse"] > 0 and tops["Fine"] > 0
    drawn = result.sheet[::-1]  # top row first, as the sheet is laid out
    width = result.size[0]
    left, top = width + 6 - 4, sheet.LABEL + 18  # the bar's column, below its title line
    lines = [line for name, value in tops.items() for line in (name, f"≥{value:.3g}")]
    for index, line in enumerate(lines):
        ink = labels.text_coverage(line, sheet.BAR - 6, sheet.LEGEND_LINE, sheet.LEGEND_SIZE, "LEFT")
        if ink is None:
            pytest.skip("this Blender cannot draw text into an image")
        y = top + index * sheet.LEGEND_LINE
        region = drawn[y:y + sheet.LEGEND_LINE, left:left + sheet.BAR - 6, 3]
        assert ink.max() > 0.5, line
        np.testing.assert_allclose(region, ink[::-1], atol=1e-6, err_msg=line)


def test_a_title_too_wide_for_a_small_tile_ends_in_an_ellipsis_not_cut_at_both_sides(installed):
    """At 64-pixel tiles the titles were clipped at both edges ("g − Phong|" for
    "|Gouraud − Phong|", a stranger's pass): shrunk as far as it may go, the text that is
    still too wide loses its end to "…", and no ink reaches the strip's edges."""
    labels, sheet = installed("addon.blender.labels"), installed("addon.targets.sheet")
    long = "|Gouraud − Phong|, per object (Gouraud)"
    ink = labels.text_coverage(long, 64, sheet.LABEL, 22)
    if ink is None:
        pytest.skip("this Blender cannot draw text into an image")
    assert ink.max() > 0.5, "something is written"
    assert ink[:, :2].max() == 0 and ink[:, -2:].max() == 0, "nothing cut at the edges"
    short = labels.text_coverage("Phong", 64, sheet.LABEL, 22)
    assert short[:, :2].max() == 0 and short.max() > 0.5
