"""``make docs``: the pictures in docs/ and the README, rendered from the real add-on.

Bakes the demo scene with every model and renders each colour attribute (Cycles showing
the attribute as emission, so the picture is the add-on's bake), then writes
``docs/images/flat_vs_gouraud.png`` (the README's picture) and ``docs/images/models.png``
(all four, labelled: on colour attributes Phong and fast Phong equal Gouraud).

Then bakes Keenan Crane's Spot (``shared/meshes/spot.obj`` beside the checkout, or beside
the main checkout of a worktree, or in ``$SHADING_MODELS_MESHES``; without it the script
stops), decimated to a tenth of its faces, with every model into a 512² image texture
(margin 4, see showcase.bake_image), and writes ``docs/images/image_models_textures.png``
(the four textures) and ``docs/images/image_models_renders.png`` (Spot rendered with each, through
the bake's preview material), both in the order flat, Gouraud, Phong, fast Phong.

And ``docs/images/preview_sheet.png``: the preview operator's sheet of the demo scene
with every extra (the difference maps and the Mach bands), and ``preview_fast_phong.png``:
the same with fast Phong's method alone (no fallback), whose error map shows the method's
own error.

Last, the figures the pages quote between ``<!-- figure: … -->`` markers
(``docs/demo_figures.py``, ``docs/figures.py``): the Mach-band scales and preview timings
of docs/user-guide.md, the counts of docs/engines.md, and the lesson pictures' own.

Then the lesson's pictures of docs/theory.md, each from its own small scene
(``docs/lesson_pictures.py``): ``terms.png``, ``shadows.png``, ``occlusion.png``, ``sweep_ka.png``, ``sweep_kd.png``,
``sweep_ks.png``, ``sweep_n.png``, ``vectors.png``, ``four_models.png``, ``gouraud_highlights.png``,
``mach_bands.png``, ``mach_profile.png``, ``phong_blinn.png``, ``flat_validity.png`` and
``rgb_cmyk.png``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import blender_env  # noqa: E402

bpy = blender_env.start_or_exit("make_pictures")
import demo_figures  # noqa: E402  (docs/, beside this script)
import lesson_pictures  # noqa: E402
import showcase  # noqa: E402

IMAGES = blender_env.REPO / "docs" / "images"
SPOT_VARIABLE = "SHADING_MODELS_MESHES"  # a folder holding spot.obj, to use instead of shared/meshes


def shared_meshes() -> list[Path]:
    """Where spot.obj may be: $SHADING_MODELS_MESHES, then ``shared/meshes`` beside the
    checkout, then beside the main checkout of a git worktree (its common git folder's parent)."""
    folders = [Path(os.environ[SPOT_VARIABLE])] if os.environ.get(SPOT_VARIABLE) else []
    folders.append(blender_env.REPO.parent / "shared" / "meshes")
    try:
        common = subprocess.run(
            ["git", "rev-parse", "--path-format=absolute", "--git-common-dir"], cwd=blender_env.REPO,
            capture_output=True, text=True, check=True,
        ).stdout.strip()
        folders.append(Path(common).parent.parent / "shared" / "meshes")
    except (OSError, subprocess.CalledProcessError):
        pass  # not a git checkout: the folders above only
    return folders


def find_spot() -> Path:
    """spot.obj, or exit: the image-bake pictures and their captions are of Spot, so a
    stand-in would put the wrong pictures into docs/."""
    folders = shared_meshes()
    for folder in folders:
        if (folder / "spot.obj").is_file():
            return folder / "spot.obj"
    looked = ", ".join(str(f) for f in dict.fromkeys(folders))
    raise SystemExit(f"make_pictures: no spot.obj in {looked}: set {SPOT_VARIABLE} to the folder that holds it")
TEXTURE_SIZE = 512
RENDER_SIZE = (400, 400)
LABELS = [showcase.ATTRIBUTES[m] for m in showcase.MODELS]
# On a colour attribute the samples are the vertices: Phong and fast Phong equal Gouraud there.
VERTEX_LABELS = [
    f"{showcase.ATTRIBUTES[m]} (= Gouraud on vertex colours)" if m in ("PHONG", "FAST_PHONG") else showcase.ATTRIBUTES[m]
    for m in showcase.MODELS
]


def vertex_color_pictures(oiio, work: Path) -> list[Path]:
    objects = showcase.build_demo_scene()
    showcase.bake_all_models(objects)
    tiles = {m: showcase.render_attribute(objects, showcase.ATTRIBUTES[m], work / f"{m}.png") for m in showcase.MODELS}
    return [
        showcase.contact_sheet(oiio, [tiles["FLAT"], tiles["GOURAUD"]], IMAGES / "flat_vs_gouraud.png"),
        showcase.contact_sheet(oiio, [tiles[m] for m in showcase.MODELS], IMAGES / "models.png", labels=VERTEX_LABELS),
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
    alone = IMAGES / "preview_fast_phong.png"
    result = bpy.ops.shading_models.preview(
        resolution=400, models={"PHONG", "FAST_PHONG"}, extras={"FAST_PHONG_ERROR"}, fast_phong_tolerance=1e6,
        filepath=str(alone),
    )
    if result != {"FINISHED"}:
        raise SystemExit(f"preview of fast Phong alone returned {result}")
    return [path, alone]


def image_pictures(oiio, work: Path, mesh: Path) -> list[Path]:
    spot = showcase.build_spot_scene(mesh, decimate=0.1, size=RENDER_SIZE)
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


def lesson_pictures_all(oiio, work: Path) -> list[Path]:
    """The pictures of docs/theory.md (see lesson_pictures.py for each scene)."""
    lesson = lesson_pictures
    return [
        lesson.terms_picture(oiio, IMAGES / "terms.png"),
        lesson.shadows_picture(oiio, IMAGES / "shadows.png"),
        lesson.occlusion_picture(oiio, IMAGES / "occlusion.png"),
        *(lesson.sweep_picture(oiio, IMAGES / f"sweep_{'n' if c == 'shininess' else c}.png", c) for c in lesson.SWEEPS),
        lesson.vectors_picture(oiio, IMAGES / "vectors.png"),
        lesson.four_models_picture(oiio, IMAGES / "four_models.png"),
        lesson.gouraud_highlights_picture(oiio, work, IMAGES / "gouraud_highlights.png"),
        lesson.mach_bands_picture(oiio, IMAGES / "mach_bands.png"),
        lesson.mach_profile_picture(oiio, IMAGES / "mach_profile.png"),
        lesson.phong_blinn_picture(oiio, IMAGES / "phong_blinn.png"),
        lesson.flat_validity_picture(oiio, work, IMAGES / "flat_validity.png"),
        lesson.rgb_cmyk_picture(oiio, work, IMAGES / "rgb_cmyk.png"),
    ]


def main() -> int:
    started = time.perf_counter()
    spot = find_spot()  # before anything is written
    oiio = blender_env.open_image_io()
    with tempfile.TemporaryDirectory(prefix="shading-models-docs-") as folder:
        work = Path(folder)
        written = (
            vertex_color_pictures(oiio, work) + preview_pictures() + image_pictures(oiio, work, spot)
            + lesson_pictures_all(oiio, work)
        )
    for path in written:
        print(f"wrote {path.relative_to(blender_env.REPO)}")
    for figure in demo_figures.write_all():
        print(f"wrote the figure {figure}")
    print(f"make_pictures: {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
