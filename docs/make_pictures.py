"""``make docs``: the pictures in docs/ and the README, rendered from the real add-on.

Bakes the demo scene with every model and renders each colour attribute (Cycles showing
the attribute as emission, so the picture is the add-on's bake), then writes
``docs/images/flat_vs_gouraud.png`` (the README's picture) and ``docs/images/models.png``.

Then bakes Keenan Crane's Spot (``../shared/meshes/spot.obj`` beside the repo, decimated
to a tenth of its faces; a UV sphere when the file is missing) with every model into a
512² image texture, and writes ``docs/images/image_models_textures.png`` (the four
textures) and ``docs/images/image_models_renders.png`` (Spot rendered with each, through
the bake's preview material), both in the order flat, Gouraud, Phong, fast Phong.

And ``docs/images/preview_sheet.png``: the preview operator's sheet of the demo scene
with every extra (the difference maps and the Mach bands).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import blender_env  # noqa: E402

bpy = blender_env.start_or_exit("make_pictures")
import showcase  # noqa: E402

IMAGES = blender_env.REPO / "docs" / "images"
SPOT = blender_env.REPO.parent / "shared" / "meshes" / "spot.obj"
TEXTURE_SIZE = 512
RENDER_SIZE = (400, 400)
LABELS = [showcase.ATTRIBUTES[m] for m in showcase.MODELS]


def vertex_color_pictures(oiio, work: Path) -> list[Path]:
    objects = showcase.build_demo_scene()
    showcase.bake_all_models(objects)
    tiles = {m: showcase.render_attribute(objects, showcase.ATTRIBUTES[m], work / f"{m}.png") for m in showcase.MODELS}
    return [
        showcase.contact_sheet(oiio, [tiles["FLAT"], tiles["GOURAUD"]], IMAGES / "flat_vs_gouraud.png"),
        showcase.contact_sheet(oiio, [tiles[m] for m in showcase.MODELS], IMAGES / "models.png"),
    ]


def preview_pictures() -> list[Path]:
    """The preview operator's own sheet of the demo scene: four models and every extra."""
    objects = showcase.build_demo_scene()
    showcase.select_only(objects)
    path = IMAGES / "preview_sheet.png"
    result = bpy.ops.shading_models.preview(
        resolution=400, extras={"DIFFERENCE", "FAST_PHONG_ERROR", "MACH_BANDS"}, filepath=str(path)
    )
    if result != {"FINISHED"}:
        raise SystemExit(f"preview returned {result}")
    return [path]


def image_pictures(oiio, work: Path) -> list[Path]:
    spot = showcase.build_spot_scene(SPOT, decimate=0.1, size=RENDER_SIZE)
    print(f"{spot.name}: {len(spot.data.polygons):,} faces after decimation")
    textures, renders = [], []
    for model in showcase.MODELS:
        textures.append(showcase.bake_image(spot, model, work / f"texture_{model.lower()}.png", TEXTURE_SIZE))
        renders.append(showcase.render(work / f"render_{model.lower()}.png", RENDER_SIZE, samples=16))
    columns = len(showcase.MODELS)
    return [
        showcase.contact_sheet(
            oiio, textures, IMAGES / "image_models_textures.png", columns=columns, labels=LABELS, backdrop=0.82, gap=16,
        ),
        showcase.contact_sheet(oiio, renders, IMAGES / "image_models_renders.png", columns=columns, labels=LABELS),
    ]


def main() -> int:
    started = time.perf_counter()
    oiio = blender_env.open_image_io()
    with tempfile.TemporaryDirectory(prefix="shading-models-docs-") as folder:
        work = Path(folder)
        written = vertex_color_pictures(oiio, work) + preview_pictures() + image_pictures(oiio, work)
    for path in written:
        print(f"wrote {path.relative_to(blender_env.REPO)}")
    print(f"make_pictures: {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
