"""Every panel draws in background mode, and every ``prop()`` it draws names a real property."""

import bpy
import pytest

import scenes
from panel_draw import Context, draw


@pytest.fixture
def lit_scene():
    sphere = scenes.uv_sphere()
    material = scenes.material("Panel")
    sphere.data.materials.append(material)
    light = scenes.sun()
    return Context(scene=bpy.context.scene, material=material, light=light.data, object=sphere)


def test_material_panel(lit_scene):
    log = draw("SHADING_MODELS_PT_material", lit_scene)
    props = [n for kind, n in log if kind == "prop"]
    assert props == ["ka", "kd", "diffuse_source", "ks", "shininess", "specular_color", "specular_model"]
    assert ("operator", "shading_models.specular_from_principled") in log
    # The default source, Base Color: what it reads and its colour (Blender 4.5's new materials have no nodes).
    reads = "The viewport colour (the material has no nodes)" if lit_scene.material.node_tree is None else "The Base Color value of 'Principled BSDF'"
    assert ("label", reads) in log
    assert ("label", "RGB 231 231 231 · CMYK 0 0 0 9 %") in log


def test_material_panel_shows_the_custom_colour_or_what_the_base_color_reads(lit_scene):
    material = lit_scene.material
    material.shading_models.diffuse_source = "CUSTOM"
    log = draw("SHADING_MODELS_PT_material", lit_scene)
    assert ("prop", "diffuse_color") in log and ("operator", "shading_models.diffuse_from_base") in log
    material.shading_models.diffuse_source = "BASE_COLOR"
    image = scenes.image("albedo", scenes.pattern(4, 4))
    textured = scenes.textured_material("Textured", image)
    lit_scene.object.data.materials[0] = textured
    log = draw("SHADING_MODELS_PT_material", scenes_context(lit_scene, textured))
    assert ("label", "Image Texture 'albedo' through UVMap") in log and ("prop", "diffuse_color") not in log
    tree = textured.node_tree
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.name = "Blend"
    tree.links.new(mix.outputs["Result"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    log = draw("SHADING_MODELS_PT_material", scenes_context(lit_scene, textured))
    assert ("label", "The Base Color of material 'Textured' comes from Mix 'Blend', which the add-on cannot read") in log
    assert ("prop", "diffuse_color") in log  # what is used instead
    textured.shading_models.diffuse_source = "CYCLES_ALBEDO"
    assert ("prop", "albedo_resolution") in draw("SHADING_MODELS_PT_material", scenes_context(lit_scene, textured))


def scenes_context(context, material):
    return Context(scene=context.scene, material=material, light=context.light, object=context.object)


def test_light_and_scene_panels(lit_scene):
    assert ("prop", "intensity") in draw("SHADING_MODELS_PT_light", lit_scene)
    props = [n for kind, n in draw("SHADING_MODELS_PT_scene", lit_scene) if kind == "prop"]
    assert props == ["ambient_color", "ambient_intensity", "attenuation"]


def test_sidebar_panel_passes_its_settings_to_the_operators(lit_scene):
    log = draw("SHADING_MODELS_PT_sidebar", lit_scene)
    assert ("operator", "shading_models.bake") in log and ("operator", "shading_models.recompute_normals") in log
    assert ("operator", "shading_models.preview") in log
    assert not [text for kind, text in log if kind == "label" and text.startswith("Lit by")], "no bake yet: no lights listed"


def test_the_sidebar_lists_the_lights_the_last_bake_used(lit_scene):
    scenes.point_light((0, 0, 3), name="Hidden")
    bpy.data.objects["Hidden"].hide_set(True)  # hidden in the viewport: it still counts
    scenes.camera()
    scenes.select_only(lit_scene.object)
    assert bpy.ops.shading_models.bake() == {"FINISHED"}
    assert ("label", "Lit by: Sun, Hidden") in draw("SHADING_MODELS_PT_sidebar", lit_scene)


def test_diffuse_from_base_colour_reads_the_principled_bsdf_else_the_viewport_colour():
    sphere = scenes.uv_sphere()
    material = scenes.material("Base")
    if material.node_tree is None:  # Blender 4.5 makes new materials without nodes
        material.use_nodes = True
    principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    principled.inputs["Base Color"].default_value = (0.1, 0.2, 0.3, 1.0)
    material.diffuse_color = (0.7, 0.6, 0.5, 1.0)
    sphere.data.materials.append(material)
    scenes.select_only(sphere)
    assert bpy.ops.shading_models.diffuse_from_base() == {"FINISHED"}
    assert tuple(round(c, 6) for c in material.shading_models.diffuse_color) == (0.1, 0.2, 0.3)
    material.node_tree.nodes.remove(principled)
    assert bpy.ops.shading_models.diffuse_from_base() == {"FINISHED"}
    assert tuple(round(c, 6) for c in material.shading_models.diffuse_color) == (0.7, 0.6, 0.5)


def test_the_sidebars_normal_settings_reach_the_bake_and_the_preview(lit_scene):
    settings = lit_scene.scene.shading_models
    settings.respect_sharp, settings.weighting = True, "ANGLE"
    log = draw("SHADING_MODELS_PT_sidebar", lit_scene)
    assert ("prop", "respect_sharp") in log
    passed = dict(entry for kind, entry in log if kind == "settings")
    for operator in ("shading_models.bake", "shading_models.preview"):
        assert passed[operator]["respect_sharp"] is True and passed[operator]["weighting"] == "ANGLE"


def test_under_the_preview_material_the_panel_and_its_operators_edit_what_bakes_read(lit_scene):
    """After a bake with the preview, the slot's active material is the preview: the panel
    shows, and From Base Colour writes, the material the bake reads through it (a stranger's
    pass edited the preview's kd, which no bake reads, and read its grey as the base colour)."""
    sphere, real = lit_scene.object, lit_scene.material
    scenes.camera()
    scenes.select_only(sphere)
    real.shading_models.diffuse_source = "CUSTOM"
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    preview = sphere.active_material
    assert preview is not real and preview.name.startswith("Shading Models Preview")
    owners = []
    log = draw("SHADING_MODELS_PT_material", scenes_context(lit_scene, preview), owners)
    assert ("label", "The bake's preview: bakes read 'Panel', shown here") in log
    assert owners and all(owner == real for owner in owners)
    principled = real.node_tree.nodes.get("Principled BSDF") if real.node_tree else None
    if principled is not None:
        principled.inputs["Base Color"].default_value = (0.9, 0.1, 0.1, 1.0)
    else:
        real.diffuse_color = (0.9, 0.1, 0.1, 1.0)
    with bpy.context.temp_override(object=sphere, material=preview):
        assert bpy.ops.shading_models.diffuse_from_base() == {"FINISHED"}
    assert tuple(round(c, 3) for c in real.shading_models.diffuse_color) == (0.9, 0.1, 0.1)
    assert tuple(preview.shading_models.diffuse_color) != tuple(real.shading_models.diffuse_color)


def test_the_preview_over_an_empty_slot_says_bakes_use_the_default_coefficients():
    sphere = scenes.uv_sphere()  # no material slot: the preview adds one
    scenes.sun()
    scenes.camera()
    scenes.select_only(sphere)
    assert bpy.ops.shading_models.bake(model="GOURAUD", preview_material=True) == {"FINISHED"}
    preview = sphere.active_material
    context = Context(scene=bpy.context.scene, material=preview, object=sphere)
    log = draw("SHADING_MODELS_PT_material", context)
    assert log == [("label", "The bake's preview over an empty slot: bakes use the default coefficients")]
    with bpy.context.temp_override(object=sphere, material=preview):
        assert not bpy.ops.shading_models.diffuse_from_base.poll()


def test_from_base_colour_on_a_textured_base_color_says_it_used_the_unlinked_value(capfd):
    """It copied the hidden 0.8 grey of a Base Color an Image Texture drives, without a word
    (a stranger's pass): the copy is still the socket's value, and a warning says so."""
    sphere = scenes.uv_sphere()
    image = scenes.image("albedo", scenes.pattern(4, 4))
    textured = scenes.textured_material("Textured", image)
    sphere.data.materials.append(textured)
    capfd.readouterr()
    with bpy.context.temp_override(object=sphere, material=textured):
        assert bpy.ops.shading_models.diffuse_from_base() == {"FINISHED"}
    out = capfd.readouterr().out
    assert "The Base Color of Principled BSDF 'Principled BSDF' is linked to Image Texture 'Albedo'" in out
    plain = scenes.material("Plain")
    sphere.data.materials.append(plain)
    with bpy.context.temp_override(object=sphere, material=plain):
        assert bpy.ops.shading_models.diffuse_from_base() == {"FINISHED"}
    assert "is linked to" not in capfd.readouterr().out
