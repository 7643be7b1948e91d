"""The built-in demo scene, Spot for image bakes, and pictures of what the bakes give
(for ``make demo`` and docs).

Pictures are rendered by Cycles through the bake's preview material (emission from the
colour attribute or the baked image), so what you see is the add-on's bake and not
Cycles' lighting.
"""

from __future__ import annotations

import importlib
import os
import time
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

MODELS = ("FLAT", "GOURAUD", "PHONG", "FAST_PHONG")
ATTRIBUTES = {"FLAT": "Flat", "GOURAUD": "Gouraud", "PHONG": "Phong", "FAST_PHONG": "Fast Phong"}


def _material(name, **coefficients):
    """A material with the add-on's coefficients; a ``diffuse_color`` given is its Od
    (diffuse source CUSTOM: the default source, the Principled BSDF's grey Base Color,
    would ignore it)."""
    material = bpy.data.materials.new(name)
    if "diffuse_color" in coefficients:
        coefficients.setdefault("diffuse_source", "CUSTOM")
    for key, value in coefficients.items():
        setattr(material.shading_models, key, value)
    return material


def _light(name, kind, location, color, intensity, look_at=(0, 0, 0)):
    data = bpy.data.lights.new(name, kind)
    data.color = color
    data.shading_models.intensity = intensity
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    # A light's +Z axis points back at where it shines from: aim −Z at the scene.
    obj.rotation_euler = (Vector(look_at) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    return obj


def build_demo_scene() -> list:
    """Three coarse objects with their own materials, two coloured lights and a camera."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.shading_models.ambient_color = (0.55, 0.65, 1.0)
    scene.shading_models.ambient_intensity = 1.0
    scene.shading_models.attenuation = (1.0, 0.02, 0.005)
    bpy.ops.mesh.primitive_monkey_add(location=(-2.7, 0, 0.1), rotation=(0, 0, 0.35))
    monkey = bpy.context.object
    monkey.data.materials.append(
        _material("Red plastic", ka=0.15, kd=0.75, ks=0.6, shininess=40, diffuse_color=(0.8, 0.08, 0.05))
    )
    bpy.ops.mesh.primitive_torus_add(location=(0, 0, 0), rotation=(1.1, 0, 0), major_segments=32, minor_segments=12)
    torus = bpy.context.object
    torus.data.materials.append(
        _material(
            "Gold", ka=0.2, kd=0.6, ks=0.8, shininess=25, diffuse_color=(0.85, 0.55, 0.1),
            specular_color=(1.0, 0.85, 0.5), specular_model="BLINN",
        )
    )
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, location=(2.7, 0, 0))
    ball = bpy.context.object
    ball.data.materials.append(_material("Blue", ka=0.2, kd=0.8, ks=0.5, shininess=60, diffuse_color=(0.1, 0.25, 0.8)))
    _light("Warm key", "POINT", (-3.0, -4.0, 5.0), (1.0, 0.85, 0.7), 1.3)
    _light("Cool fill", "SUN", (4.0, -2.0, 3.0), (0.45, 0.55, 1.0), 0.5)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location = (0.0, -10.5, 3.2)
    camera.rotation_euler = (Vector((0, 0, 0)) - camera.location).to_track_quat("-Z", "Y").to_euler()
    camera.data.lens = 46
    scene.collection.objects.link(camera)
    scene.camera = camera
    bpy.context.view_layer.update()
    return [monkey, torus, ball]


def build_spot_scene(mesh: Path, decimate: float | None = 0.1, size=(400, 400)):
    """Keenan Crane's Spot (or a UV sphere when ``mesh`` is missing), one material, a warm
    point key light, a cool sun fill and a camera framing it. With ``decimate`` a Decimate
    (collapse) modifier of that ratio is applied first, keeping the UVs, so the faces are
    large enough for the models to differ. Returns the object."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.shading_models.ambient_color = (0.6, 0.7, 1.0)
    scene.shading_models.ambient_intensity = 1.0
    if mesh.is_file():
        bpy.ops.wm.obj_import(filepath=str(mesh))
        obj = bpy.context.selected_objects[0]
    else:
        print(f"{mesh} is missing: baking a UV sphere instead of Spot")
        bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.5, location=(0, 0, 0.5))
        obj = bpy.context.object
    select_only([obj])
    if decimate:
        modifier = obj.modifiers.new("Decimate", "DECIMATE")
        modifier.ratio = decimate
        with bpy.context.temp_override(object=obj, active_object=obj):
            bpy.ops.object.modifier_apply(modifier=modifier.name)
    obj.data.materials.clear()
    obj.data.materials.append(
        _material(
            "Spot", ka=0.1, kd=0.75, ks=0.8, shininess=30, diffuse_color=(0.72, 0.4, 0.3),
            specular_color=(1.0, 1.0, 1.0),
        )
    )
    bpy.context.view_layer.update()
    points = [obj.matrix_world @ v.co for v in obj.data.vertices]
    centre = sum(points, Vector()) / len(points)
    # Spot faces +Y after the OBJ import; the camera is in front of her, to her right, a little above.
    view = Vector((0.75, 1.0, 0.35)).normalized()
    _light("Warm key", "POINT", centre + Vector((2.6, 0.9, 2.2)), (1.0, 0.88, 0.72), 1.2, look_at=centre)
    _light("Cool fill", "SUN", centre + Vector((-2.0, 1.2, 0.4)), (0.55, 0.65, 1.0), 0.4, look_at=centre)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.data.lens = 60
    camera.rotation_euler = (-view).to_track_quat("-Z", "Y").to_euler()
    # Fit in the frame that will be rendered (the fit depends on its aspect).
    scene.render.resolution_x, scene.render.resolution_y = size
    bpy.context.view_layer.update()
    location, _ = camera.camera_fit_coords(bpy.context.evaluated_depsgraph_get(), [x for p in points for x in p])
    camera.location = centre + (Vector(location) - centre) * 1.15  # a little room around her
    bpy.context.view_layer.update()
    return obj


def albedo_pattern(size: int = 512) -> np.ndarray:
    """(size, size, 4) 8-bit values (k/255), rows from the bottom: a procedural texture
    written with numpy, a checker of 16 × 16 squares over a hue sweep in u and a
    brightness ramp in v, with thin dark rings, so textured shading shows at a glance."""
    u, v = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size)
    hue = np.stack([np.cos(2 * np.pi * (u - k / 3)) * 0.5 + 0.5 for k in range(3)], -1)
    checker = ((np.floor(u * 16) + np.floor(v * 16)) % 2)[..., None]
    rgb = hue * (0.45 + 0.55 * v[..., None]) * (0.55 + 0.45 * checker)
    rings = np.abs(np.sin(np.hypot(u - 0.5, v - 0.5) * 24 * np.pi)) < 0.15
    rgb[rings] *= 0.25
    pixels = np.ones((size, size, 4), np.float32)
    pixels[..., :3] = np.round(np.clip(rgb, 0, 1) * 255) / 255
    return pixels


def texture_spot(obj, size: int = 512):
    """Give ``obj`` (Spot) a material whose Principled BSDF's Base Color is an Image
    Texture of :func:`albedo_pattern` (packed), so the bakes take Od from it."""
    image = bpy.data.images.new("Spot albedo", size, size, alpha=True)
    image.pixels.foreach_set(albedo_pattern(size).ravel())
    image.pack()
    material = _material("Spot textured", ka=0.15, kd=0.8, ks=0.35, shininess=30)
    if material.node_tree is None:  # Blender 4.5 makes new materials without nodes
        material.use_nodes = True
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    tree.links.new(node.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return material


def spot_mesh() -> Path:
    """Spot's OBJ: ``$SHADING_MODELS_MESHES/spot.obj``, else ``../shared/meshes/spot.obj`` beside the repo."""
    folder = os.environ.get("SHADING_MODELS_MESHES")
    return Path(folder) / "spot.obj" if folder else Path(__file__).resolve().parents[2] / "shared" / "meshes" / "spot.obj"


def bake_image(obj, model: str, path: Path, resolution: int = 512) -> Path:
    """Bake ``model`` into an image texture of ``obj``, saved as an 8-bit PNG at ``path``,
    and show it through the preview material."""
    select_only([obj])
    result = bpy.ops.shading_models.bake(
        model=model, target="IMAGE", resolution=resolution, margin=4, float_image=True, filepath=str(path),
        preview_material=True,
    )
    if result != {"FINISHED"}:
        raise RuntimeError(f"image bake {model} returned {result}")
    return path


def select_only(objects) -> None:
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0]


def timed(fn, *args, **kwargs) -> tuple[object, float]:
    start = time.perf_counter()
    result = fn(*args, **kwargs)
    return result, time.perf_counter() - start


def bake_all_models(objects) -> dict[str, float]:
    """Every model into its colour attribute; seconds per model."""
    select_only(objects)
    seconds = {}
    for model in MODELS:
        result, seconds[model] = timed(bpy.ops.shading_models.bake, model=model, preview_material=True)
        if result != {"FINISHED"}:
            raise RuntimeError(f"bake {model} returned {result}")
    return seconds


def render_attribute(objects, attribute: str, path: Path, size=(640, 300)) -> Path:
    """Render the objects showing ``attribute`` through the bake's preview material."""
    for obj in objects:
        colors = obj.data.color_attributes
        colors.render_color_index = list(colors.keys()).index(attribute)
    return render(path, size)


def render(path: Path, size=(640, 300), samples: int = 8) -> Path:
    """Render the scene's camera with Cycles (CPU, Standard view, transparent film) to a PNG."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return path


LABEL_HEIGHT = 44


def text_alpha(oiio, text: str, width: int, height: int, size: int = 26) -> np.ndarray | None:
    """(height, width) coverage of ``text``, top row first, drawn by the add-on's labels
    (Blender's own font renderer); None when this Blender cannot draw into an ImBuf."""
    labels = importlib.import_module("bl_ext.user_default.shading_models.addon.blender.labels")
    coverage = labels.text_coverage(text, width, height, size)
    return None if coverage is None else coverage[::-1]


def contact_sheet(
    oiio, tiles: list[Path], path: Path, columns: int = 2, labels: list[str] | None = None,
    backdrop: float | None = None, gap: int = 0,
) -> Path:
    """Tiles side by side in a grid, on a light background, written through OpenImageIO.

    ``labels`` (one per tile) are drawn above each tile when Blender can draw text
    (see :func:`text_alpha`); ``backdrop`` fills each tile's transparent texels with that
    grey, so a texture's square shows against the sheet; ``gap`` pixels of background
    separate the tiles."""
    images = [oiio.ImageBuf(str(t)).get_pixels(oiio.FLOAT) for t in tiles]
    height, width, _ = images[0].shape
    rows = -(-len(images) // columns)
    label_alphas = [text_alpha(oiio, text, width, LABEL_HEIGHT) for text in labels] if labels else []
    label = LABEL_HEIGHT if label_alphas and all(a is not None for a in label_alphas) else 0
    if labels and not label:
        print(f"this Blender cannot draw text into images: {path.name} has no labels ({', '.join(labels)})")
    cell, stride = label + height, width + gap
    sheet = np.full((rows * cell + (rows - 1) * gap, columns * stride - gap, 3), 0.94, np.float32)
    for index, image in enumerate(images):
        r, c = divmod(index, columns)
        rgb, alpha = image[..., :3], image[..., 3:4]
        background = np.full_like(rgb, 0.94 if backdrop is None else backdrop)
        top, left = r * (cell + gap) + label, c * stride
        sheet[top:top + height, left:left + width] = rgb * alpha + background * (1 - alpha)
        if label:
            coverage = label_alphas[index][..., None]
            strip = sheet[top - label:top, left:left + width]
            strip[:] = strip * (1 - coverage) + 0.15 * coverage
    out = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 3, oiio.UINT8))
    out.set_pixels(oiio.ROI(0, sheet.shape[1], 0, sheet.shape[0]), sheet)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not out.write(str(path)):
        raise RuntimeError(f"writing {path} failed: {out.geterror()}")
    return path
