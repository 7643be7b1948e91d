"""The demo scene's figures that the docs quote, measured on the add-on (``make docs``).

- docs/user-guide.md ``demo-mach-scales``: the preview's report of the Mach-band map's
  per-object scales, for the demo scene at 512 px (``make demo``'s preview);
- docs/user-guide.md ``demo-preview-timings``: that preview's time at 1, 4, 9 and 16
  samples per pixel, through ``bpy.ops`` (what a user waits for), medians of three;
- docs/engines.md ``demo-over-one``: how many vertices of the demo's float Gouraud bake
  are above 1 in some channel, per object.

:func:`measure` returns the ones that do not depend on the machine;
``tests/integration/test_doc_figures.py`` compares them with the pages. Import after
``blender_env`` has started Blender with the add-on (make_pictures.py and the tests do).
"""

from __future__ import annotations

import importlib
import statistics
import sys
import time
from pathlib import Path

import bpy
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import figures  # noqa: E402  (docs/, beside this module)
import showcase  # noqa: E402

ADDON = "bl_ext.user_default.shading_models"
PREVIEW_RESOLUTION = 512  # make demo's preview sheet
EXTRAS = ("DIFFERENCE", "FAST_PHONG_ERROR", "MACH_BANDS")
SAMPLES = (1, 4, 9, 16)


def _module(name: str):
    return importlib.import_module(f"{ADDON}.addon.{name}")


def preview_results(objects, **options):
    """The preview target's results for ``objects`` (its ``Preview``: scales, seconds, …)."""
    targets, surface = _module("targets"), _module("surface")
    showcase.select_only(objects)
    settings = targets.preview.PreviewOptions(**options)
    return targets.run(targets.preview.TARGET, surface.gather(bpy.context, objects), settings)


def preview_report(objects, **options) -> list[str]:
    """The preview target's report lines for ``objects``, as the operator reports them."""
    preview = _module("targets").preview
    results = preview_results(objects, **options)
    return [message for _, message in preview.TARGET.reports(results, preview.PreviewOptions(**options))]


def mach_scales() -> str:
    """The report's Mach-band line for the demo scene at PREVIEW_RESOLUTION."""
    objects = showcase.build_demo_scene()
    lines = preview_report(objects, resolution=PREVIEW_RESOLUTION, extras=EXTRAS)
    [line] = [line for line in lines if line.startswith("Mach bands")]
    return line


def over_one() -> str:
    """Per object of the demo scene, how many vertices its float Gouraud bake puts above 1."""
    objects = showcase.build_demo_scene()
    showcase.select_only(objects)
    if bpy.ops.shading_models.bake(model="GOURAUD", name="Over one") != {"FINISHED"}:
        raise RuntimeError("the demo's Gouraud bake failed")
    counts = {}
    for obj in objects:
        attribute = obj.data.color_attributes["Over one"]
        if attribute.domain != "POINT":
            raise RuntimeError(f"{obj.name}'s Gouraud bake is per corner: the count would not be of vertices")
        values = np.empty(len(attribute.data) * 4, np.float32)
        attribute.data.foreach_get("color", values)
        counts[obj.name] = (int((values.reshape(-1, 4)[:, :3] > 1.0).any(axis=1).sum()), len(attribute.data))
    names = {"Suzanne": "monkey", "Torus": "torus", "Icosphere": "icosphere"}
    said = [f"{above} of the {names[name]}'s {total}" for name, (above, total) in counts.items() if above]
    if not said:
        return "none of its vertices"
    said[0] += " vertices"
    return said[0] if len(said) == 1 else ", ".join(said[:-1]) + " and " + said[-1]


def preview_timings() -> str:
    """The demo preview's seconds through bpy.ops at each sample count (median of 3, after one warm-up)."""
    objects = showcase.build_demo_scene()
    showcase.select_only(objects)
    bpy.ops.shading_models.preview(resolution=PREVIEW_RESOLUTION, extras=set(EXTRAS), samples="1")
    seconds = {}
    for samples in SAMPLES:
        runs = []
        for _ in range(3):
            start = time.perf_counter()
            if bpy.ops.shading_models.preview(resolution=PREVIEW_RESOLUTION, extras=set(EXTRAS),
                                              samples=str(samples)) != {"FINISHED"}:
                raise RuntimeError("the demo's preview failed")
            runs.append(time.perf_counter() - start)
        seconds[samples] = statistics.median(runs)
    *first, last = [f"{seconds[s]:.2f} s with {s} sample{'s' if s > 1 else ''}" for s in SAMPLES]
    return ", ".join(first) + " and " + last


def measure() -> dict[tuple[str, str], str]:
    """The figures that every machine measures alike: (page, name) → text."""
    return {("user-guide.md", "demo-mach-scales"): f"`{mach_scales()}`", ("engines.md", "demo-over-one"): over_one()}


def write_all() -> list[str]:
    """Measure every figure and write it into its page; the (page, name) of those that changed."""
    measured = measure()
    measured["user-guide.md", "demo-preview-timings"] = preview_timings()
    return [f"{page} {name}" for (page, name), text in measured.items() if figures.write(page, name, text)]
