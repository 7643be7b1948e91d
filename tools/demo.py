"""``make demo``: the add-on's main job on its built-in demo scene; results under ``out/``.

Builds three objects with their own materials, two coloured lights and a camera, then:
recomputes normals, bakes every model into colour attributes and into image textures
(saved as PNG), renders the preview sheet with every extra, exports it as CMYK TIFF, previews fast Phong's
method alone (no fallback to exact Phong, so its error map shows the method's own error),
renders the colour bakes with Cycles through the preview material, exports a Gouraud bake
as a .glb (the bake in COLOR_0 of an unlit material, docs/engines.md; checked by Khronos'
glTF-Validator when ``make validator`` has installed it), and saves the scene.
"""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import blender_env  # noqa: E402

bpy = blender_env.start_or_exit("demo")
import showcase  # noqa: E402

OUT = blender_env.REPO / "out"
EXTRAS = {"DIFFERENCE", "FAST_PHONG_ERROR", "MACH_BANDS"}
# glTF holds vertex colours in [0, 1] and the float bakes pass 1 in the highlights, which the
# exporter would write as they are into COLOR_0: the .glb carries an 8-bit bake, clamped as
# the screen shows it (docs/engines.md).
GLB_ATTRIBUTE = "Gouraud 8-bit"
VALIDATOR = blender_env.REPO / "tools" / "node"


def step(log: list, what: str, output: str, fn, *args, **kwargs):
    """Run one step, check it finished, and log its time."""
    result, seconds = showcase.timed(fn, *args, **kwargs)
    if isinstance(result, set) and result != {"FINISHED"}:
        raise SystemExit(f"demo: {what} returned {result}")
    log.append((what, seconds, output))
    return result


def export_glb(objects, path: Path) -> set:
    """Bake Gouraud as BYTE_COLOR with the preview material, then export the scene as a .glb
    with the exporter's defaults: that bake is COLOR_0 (the other bakes follow as COLOR_1…)."""
    showcase.select_only(objects)
    result = bpy.ops.shading_models.bake(model="GOURAUD", color_type="BYTE_COLOR", name=GLB_ATTRIBUTE,
                                         preview_material=True)
    if result != {"FINISHED"}:
        return result
    return bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB")


def validate(path: Path) -> str:
    """The validator's counts for ``path``, or why it did not run."""
    node = shutil.which("node")
    if node is None or not (VALIDATOR / "node_modules" / "gltf-validator").is_dir():
        return "not checked: `make validator` installs Khronos' glTF-Validator"
    done = subprocess.run([node, str(VALIDATOR / "validate.js"), str(path)], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"demo: the glTF-Validator failed on {path}: {done.stderr.strip()}")
    issues = json.loads(done.stdout)[0]["issues"]
    if issues["numErrors"]:
        raise SystemExit(f"demo: the glTF-Validator found {issues['numErrors']} errors in {path}: {issues['messages'][:3]}")
    return f"{issues['numErrors']} errors, {issues['numWarnings']} warnings, {issues['numInfos']} infos"


def tile_label(model: str) -> str:
    """What a tile of the contact sheet shows: each is a render of the model's colour
    attribute, and a model lit per sample (Phong, Fast Phong) is lit at the vertices there,
    as Gouraud is (the models' registry says which), so its label says so."""
    models = importlib.import_module(f"{blender_env.MODULE}.addon.shading.models").MODELS
    label = showcase.ATTRIBUTES[model]
    return f"{label}: vertex colours, as Gouraud" if models[model].vertex_colors_as else f"{label}: vertex colours"


def main() -> int:
    OUT.mkdir(exist_ok=True)
    (OUT / "images").mkdir(exist_ok=True)
    started = time.perf_counter()
    log: list[tuple[str, float, str]] = []
    objects = step(log, "build the demo scene", "3 objects, 2 lights, a camera", showcase.build_demo_scene)
    showcase.select_only(objects)
    step(log, "recompute normals", "custom normals, uniform weighting", bpy.ops.shading_models.recompute_normals)
    for model in showcase.MODELS:
        name = showcase.ATTRIBUTES[model]
        step(log, f"bake {model} → colour attribute", f"'{name}'", bpy.ops.shading_models.bake, model=model,
             preview_material=True)
    for model in showcase.MODELS:
        pattern = str(OUT / "images" / "{object}_{model}.png")
        step(
            log, f"bake {model} → 512² images", "out/images/<object>_" + model.lower() + ".png",
            bpy.ops.shading_models.bake, target="IMAGE", model=model, resolution=512, margin=4, filepath=pattern,
            name=f"{showcase.ATTRIBUTES[model]} texture",
        )
    preview = OUT / "preview.png"
    step(
        log, "preview sheet, 4 models + 3 extras", str(preview.relative_to(blender_env.REPO)),
        bpy.ops.shading_models.preview, resolution=512, extras=EXTRAS, filepath=str(preview),
    )
    cmyk = OUT / "preview_cmyk.tif"
    step(
        log, "export the sheet as CMYK TIFF", str(cmyk.relative_to(blender_env.REPO)),
        bpy.ops.shading_models.export_image, image="Shading Models Preview", filepath=str(cmyk), format="TIFF_CMYK",
    )
    # With the default tolerance fast Phong falls back to exact Phong on most of these coarse
    # triangles, so its error map is nearly black: this one shows the method's own error.
    alone = OUT / "preview_fast_phong.png"
    step(
        log, "preview of fast Phong's method alone", f"{alone.relative_to(blender_env.REPO)} (tolerance 1e6)",
        bpy.ops.shading_models.preview, resolution=512, models={"PHONG", "FAST_PHONG"}, extras={"FAST_PHONG_ERROR"},
        fast_phong_tolerance=1e6, filepath=str(alone),
    )
    oiio = blender_env.open_image_io()
    tiles = []
    for model in showcase.MODELS:
        path = OUT / f"demo_{model.lower()}.png"
        step(log, f"Cycles render of the {model} colours", str(path.relative_to(blender_env.REPO)),
             showcase.render_attribute, objects, showcase.ATTRIBUTES[model], path)
        tiles.append(path)
    sheet = OUT / "demo_sheet.png"
    step(log, "contact sheet of the renders", str(sheet.relative_to(blender_env.REPO)),
         showcase.contact_sheet, oiio, tiles, sheet, 2, [tile_label(m) for m in showcase.MODELS])
    glb = OUT / "demo.glb"
    step(log, "export the Gouraud bake as glTF", f"{glb.relative_to(blender_env.REPO)} (COLOR_0 = '{GLB_ATTRIBUTE}')",
         export_glb, objects, glb)
    checked, seconds = showcase.timed(validate, glb)
    log.append(("glTF-Validator on the .glb", seconds, checked))
    blend = OUT / "demo.blend"
    step(log, "save the scene", str(blend.relative_to(blender_env.REPO)),
         bpy.ops.wm.save_as_mainfile, filepath=str(blend), check_existing=False)
    vertices = sum(len(o.data.vertices) for o in objects)
    textured_spot(log)
    print(f"\nShading Models demo: {len(objects)} objects, {vertices:,} vertices, 2 coloured lights; a textured Spot")
    for what, seconds, output in log:
        print(f"  {what:<40} {seconds:7.3f} s  {output}")
    print(f"  {'total':<40} {time.perf_counter() - started:7.3f} s")
    return 0


def textured_spot(log: list) -> None:
    """Spot with a procedural texture (numpy) driving its Base Color, baked with its own
    colours: vertex colours (per corner where the UV seams split them), a Phong image,
    the preview sheet and a Cycles render of the image through the preview material."""
    mesh = showcase.spot_mesh()
    spot = step(log, "build the textured Spot scene", mesh.name if mesh.is_file() else "UV sphere (spot.obj missing)",
                showcase.build_spot_scene, mesh, None, RENDER_SIZE)
    step(log, "texture Spot's Base Color", "512² procedural checker × hue, packed", showcase.texture_spot, spot)
    showcase.select_only([spot])
    step(log, "bake GOURAUD (textured) → colour attribute", "'Gouraud'", bpy.ops.shading_models.bake, model="GOURAUD")
    domain = spot.data.color_attributes["Gouraud"].domain.lower()
    log[-1] = (log[-1][0], log[-1][1], f"'Gouraud', {domain} domain (the texture differs across UV seams)")
    image = OUT / "images" / "spot_textured_phong.png"
    step(log, "bake PHONG (textured) → 1024² image", str(image.relative_to(blender_env.REPO)),
         showcase.bake_image, spot, "PHONG", image, 1024)
    preview = OUT / "spot_textured_preview.png"
    step(log, "preview sheet of textured Spot, 4 models", str(preview.relative_to(blender_env.REPO)),
         bpy.ops.shading_models.preview, resolution=400, filepath=str(preview))
    render = OUT / "spot_textured.png"
    step(log, "Cycles render of the textured Phong image", str(render.relative_to(blender_env.REPO)),
         showcase.render, render, RENDER_SIZE)
    blend = OUT / "spot_textured.blend"
    step(log, "save the textured Spot scene", str(blend.relative_to(blender_env.REPO)),
         bpy.ops.wm.save_as_mainfile, filepath=str(blend), check_existing=False)


RENDER_SIZE = (480, 480)


if __name__ == "__main__":
    sys.exit(main())
