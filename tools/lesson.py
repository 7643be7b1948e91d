"""``make lesson``: the classroom scene of docs/theory.md, saved as ``out/lesson.blend``.

Four copies of one coarse sphere side by side, each baked with one shading model into an
image texture and shown through the bake's preview material, labelled with text objects;
a fifth, smoother sphere that Live keeps baked (Gouraud into its colour attribute 'Live');
one material, 'Lesson', at the worked examples' values, shared by all five; a sun, a point
light and a camera. The Live sphere is selected and active, and the sidebar set to bake it,
so a teacher opens the file, turns Live on and drags ka, kd, ks or n.

    python tools/lesson.py [OUTPUT.blend]        (make lesson: out/lesson.blend)

``tests/integration/test_lesson.py`` runs this script, opens the file in a fresh Blender
and checks that every bake in it equals a fresh one.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import blender_env  # noqa: E402

bpy = blender_env.start_or_exit("lesson")
from mathutils import Vector  # noqa: E402

OUTPUT = blender_env.REPO / "out" / "lesson.blend"
MATERIAL = "Lesson"
# docs/theory.md, worked examples 1 and 2.
EXAMPLE = {"ka": 0.2, "kd": 0.6, "ks": 0.4, "shininess": 10.0, "specular_model": "PHONG",
           "diffuse_source": "CUSTOM", "diffuse_color": (0.8, 0.4, 0.2), "specular_color": (1.0, 1.0, 1.0)}
AMBIENT = 0.5
MODELS = {"FLAT": "Flat", "GOURAUD": "Gouraud", "PHONG": "Phong", "FAST_PHONG": "Fast Phong"}
# The fast Phong sphere shows Bishop & Weimer's polynomials alone, as the docs' pictures do
# (docs/lesson_pictures.py): with the default tolerance (1/255) 75 % of this coarse sphere's
# triangles fall back to exact Phong, and its image equals Phong's to the last bit.
MODEL_OPTIONS = {"FAST_PHONG": {"fast_phong_tolerance": 1e6}}
SPACING = 2.6  # between the model spheres' centres
MODEL_ROW, LIVE_ROW = 1.2, -2.2  # z of the two rows
IMAGE_SIZE = 512
LIVE = "Live"  # the live sphere's object and the colour attribute it is baked into
COARSE, SMOOTH = (16, 8), (48, 24)  # UV sphere segments × rings: the models' and the live sphere's


def lesson_material() -> bpy.types.Material:
    """The example material. Its node tree shows the object's render colour attribute as
    it is (the attribute straight into the output, as the add-on's preview material does),
    so the Live sphere shows its bake while the Material tab shows this material's
    coefficients; its Od is the Custom colour, so the node tree plays no part in a bake."""
    mat = bpy.data.materials.new(MATERIAL)
    for key, value in EXAMPLE.items():
        setattr(mat.shading_models, key, value)
    if mat.node_tree is None:  # Blender 4.5 makes new materials without nodes
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    attribute = tree.nodes.new("ShaderNodeVertexColor")  # its empty layer name: the render colour attribute
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (300, 0)
    tree.links.new(attribute.outputs["Color"], output.inputs["Surface"])
    return mat


def sphere(name: str, size: tuple[int, int], location, mat) -> bpy.types.Object:
    bpy.ops.mesh.primitive_uv_sphere_add(segments=size[0], ring_count=size[1], radius=1.0, location=location)
    obj = bpy.context.object
    obj.name = obj.data.name = name
    bpy.ops.object.shade_smooth()
    obj.data.materials.append(mat)
    return obj


def label(words: str, location, size: float = 0.42) -> bpy.types.Object:
    """A text object facing the camera (which looks along +Y), centred at ``location``."""
    curve = bpy.data.curves.new(f"Label {words}", "FONT")
    curve.body = words
    curve.align_x, curve.align_y = "CENTER", "CENTER"
    curve.size = size
    curve.extrude = 0.01
    curve.materials.append(ink())
    obj = bpy.data.objects.new(f"Label {words}", curve)
    obj.location = location
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def ink() -> bpy.types.Material:
    """The labels' material: dark grey, unlit (an emission), so it reads the same in any view."""
    mat = bpy.data.materials.get("Label ink")
    if mat is not None:
        return mat
    mat = bpy.data.materials.new("Label ink")
    mat.diffuse_color = (0.05, 0.05, 0.05, 1.0)  # Solid view
    if mat.node_tree is None:
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (0.02, 0.02, 0.02, 1.0)
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return mat


def light(name: str, kind: str, location, intensity: float, color=(1.0, 1.0, 1.0)) -> bpy.types.Object:
    data = bpy.data.lights.new(name, kind)
    data.color = color
    data.shading_models.intensity = intensity
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    obj.rotation_euler = (Vector((0.0, 0.0, 0.0)) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    return obj


def select_only(objects) -> None:
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0]


def bake(obj, **options) -> None:
    select_only([obj])
    result = bpy.ops.shading_models.bake(**options)
    if result != {"FINISHED"}:
        raise SystemExit(f"lesson: baking {obj.name} with {options} returned {result}")


def build() -> dict[str, bpy.types.Object]:
    """The classroom scene, baked; its spheres by model (and LIVE)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.shading_models.ambient_color = (1.0, 1.0, 1.0)
    scene.shading_models.ambient_intensity = AMBIENT
    mat = lesson_material()
    spheres = {}
    for index, (model, name) in enumerate(MODELS.items()):
        x = (index - (len(MODELS) - 1) / 2) * SPACING
        spheres[model] = sphere(name, COARSE, (x, 0.0, MODEL_ROW), mat)
        label(name, (x, 0.0, MODEL_ROW - 1.45))
    spheres[LIVE] = sphere(LIVE, SMOOTH, (0.0, 0.0, LIVE_ROW), mat)
    label("Live: turn it on, then drag ka, kd, ks or n", (0.0, 0.0, LIVE_ROW - 1.45), size=0.34)
    light("Sun", "SUN", (-4.0, -6.0, 6.0), 1.0)
    light("Warm point", "POINT", (5.0, -4.0, 2.0), 0.35, color=(1.0, 0.85, 0.7))
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location = (0.0, -16.0, -0.4)
    camera.rotation_euler = (Vector((0.0, 0.0, -0.4)) - camera.location).to_track_quat("-Z", "Y").to_euler()
    camera.data.lens = 42
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.render.resolution_x, scene.render.resolution_y = 1600, 1000
    scene.world = world = bpy.data.worlds.new("Lesson")  # a light grey backdrop for renders
    world.color = (0.7, 0.7, 0.7)
    background = world.node_tree.nodes.get("Background") if world.node_tree else None
    if background is not None:  # Blender 5 makes new worlds with nodes, whose colour wins
        background.inputs["Color"].default_value = (0.7, 0.7, 0.7, 1.0)
    bpy.context.view_layer.update()
    for model, obj in spheres.items():
        if model == LIVE:
            continue
        bake(obj, model=model, target="IMAGE", resolution=IMAGE_SIZE, margin=4, float_image=True,
             name=f"Lesson {MODELS[model]}", preview_material=True, **MODEL_OPTIONS.get(model, {}))
    settings = scene.shading_models  # the sidebar: what Live bakes
    settings.model, settings.target, settings.attribute_name = "GOURAUD", "VERTEX_COLORS", LIVE
    settings.color_type = "FLOAT_COLOR"
    bake(spheres[LIVE], model="GOURAUD", target="VERTEX_COLORS", name=LIVE, color_type="FLOAT_COLOR")
    select_only([spheres[LIVE]])  # Live keeps the selected objects baked
    return spheres


def main(argv: list[str]) -> int:
    output = Path(argv[0]).resolve() if argv else OUTPUT
    output.parent.mkdir(parents=True, exist_ok=True)
    spheres = build()
    result = bpy.ops.wm.save_as_mainfile(filepath=str(output), check_existing=False)
    if result != {"FINISHED"}:
        raise SystemExit(f"lesson: saving {output} returned {result}")
    print(f"lesson: wrote {output}: {', '.join(o.name for o in spheres.values())}, one material '{MATERIAL}';"
          " open it in Blender, Material Preview, then Sidebar › Shading › Live")
    return 0


if __name__ == "__main__":
    blender_env.leave(main(sys.argv[1:]))
