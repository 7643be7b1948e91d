"""Options declared once (issue "Architecture II", item 5): every field of a target's option
dataclass reaches the operator that runs it (a property of that name and that default),
the sidebar (its buttons pass what the scene's settings hold; the rest is in the bake's
own panel), Live (which bakes with the sidebar's settings) and the command line (one
option per operator property). Derived from the dataclasses, so a new option cannot be
forgotten in one of them."""

from dataclasses import MISSING, fields

import bpy
import pytest

import scenes
from panel_draw import Context, RecordingLayout, draw
from rna_values import other_value

OPERATOR_ONLY = {"shading_models.bake": {"target"}, "shading_models.preview": set()}  # choices that are no option


@pytest.fixture
def targets(installed):
    """(operator id, target) for every target an operator runs."""
    package = installed("addon.targets")
    return [("shading_models.bake", t) for t in package.BAKE_TARGETS.values()] + [
        ("shading_models.preview", package.preview.TARGET)]


def operator_properties(idname):
    category, name = idname.split(".")
    return getattr(getattr(bpy.ops, category), name).get_rna_type().properties


def test_every_option_is_a_property_of_its_operator_with_its_default(targets):
    for idname, target in targets:
        props = operator_properties(idname)
        for f in fields(target.options):
            assert f.name in props, f"{idname} has no property for {target.options.__name__}.{f.name}"
            assert f.default is not MISSING
            prop, expected = props[f.name], f.default
            if prop.type == "ENUM" and prop.is_enum_flag:
                got, expected = set(prop.default_flag), set(expected)
            elif prop.type == "ENUM":
                got, expected = prop.default, str(expected)  # the preview's samples: '4' for 4
            else:
                got = prop.default
            if prop.type == "FLOAT":  # RNA keeps float32
                assert got == pytest.approx(expected, rel=1e-6), f"{idname}.{f.name}: {got} against {expected}"
            else:
                assert got == expected, f"{idname}.{f.name}: {got!r} against the option's {expected!r}"


def test_every_property_of_an_operator_is_an_option_of_a_target_it_runs(targets):
    for idname in OPERATOR_ONLY:
        names = {f.name for op, target in targets if op == idname for f in fields(target.options)}
        props = {p.identifier for p in operator_properties(idname) if p.identifier != "rna_type"}
        assert props - names == OPERATOR_ONLY[idname], f"{idname}: properties that reach no option"


def test_every_option_the_sidebar_holds_reaches_its_operators_and_the_rest_is_in_the_bakes_panel(targets, installed):
    settings = bpy.context.scene.shading_models
    names = installed("addon.settings").SCENE_NAMES
    held = settings.bl_rna.properties
    changed = {}
    for _, target in targets:
        for f in fields(target.options):
            scene_name = names.get(f.name, f.name)
            if scene_name in held and f.name not in changed:
                changed[f.name] = other_value(held[scene_name])
                setattr(settings, scene_name, changed[f.name])
    assert {"model", "name", "normal_source", "terms", "split_terms", "scale"} <= set(changed)
    settings.model = changed["model"] = "FAST_PHONG"  # the sidebar draws the tolerance for it
    log = draw("SHADING_MODELS_PT_sidebar", Context(scene=bpy.context.scene))
    drawn = {name for kind, name in log if kind == "prop"}
    passed = dict(entry for kind, entry in log if kind == "settings")
    for idname, target in targets:
        bake_panel = panel_of_bake(target.id) if idname == "shading_models.bake" else None
        for f in fields(target.options):
            if f.name in changed:
                assert names.get(f.name, f.name) in drawn, f"the sidebar does not draw {f.name}"
                assert passed[idname][f.name] == changed[f.name], f"the sidebar does not pass {f.name} to {idname}"
            elif bake_panel is not None:
                assert f.name in bake_panel, f"{f.name} of {target.id} is neither in the sidebar nor the bake's panel"


def panel_of_bake(target_id):
    """What the bake operator's own panel (redo panel) draws for ``target_id``."""
    log = []
    operator_type = bpy.types.SHADING_MODELS_OT_bake
    fake = Context(layout=RecordingLayout(log), target=target_id,
                   bl_rna=Context(properties=operator_properties("shading_models.bake")))
    operator_type.draw(fake, bpy.context)
    return {name for kind, name in log if kind == "prop"}


def test_live_bakes_with_every_attribute_option_the_sidebar_holds(installed):
    live, attribute = installed("addon.live"), installed("addon.targets.attribute")
    names = installed("addon.settings").SCENE_NAMES
    settings = bpy.context.scene.shading_models
    held = settings.bl_rna.properties
    expected = {}
    for f in fields(attribute.AttributeOptions):
        scene_name = names.get(f.name, f.name)
        if scene_name in held:
            setattr(settings, scene_name, other_value(held[scene_name]))
            expected[f.name] = getattr(settings, scene_name)
    options = live.options(bpy.context.scene)
    for f in fields(attribute.AttributeOptions):
        got = getattr(options, f.name)
        if f.name == "preview_material":
            assert got is False, "Live never links the preview material"
        elif f.name in expected:
            want = expected[f.name]
            order = [item.identifier for item in held[names.get(f.name, f.name)].enum_items] if isinstance(want, set) else []
            want = tuple(t for t in order if t in want) if isinstance(want, set) else want
            assert got == pytest.approx(want) if isinstance(want, float) else got == want, f"Live's {f.name}"
        else:
            assert got == f.default, f"Live's {f.name} is not the option's default"


def test_every_operator_property_is_an_option_of_the_command_line(installed):
    parser = installed("addon.cli.parser")
    commands = installed("addon.cli.commands").COMMANDS
    _, parsers = parser.build_parser(installed("addon.cli.invocation").blender_invocation())
    for command in ("bake", "preview"):
        given = parsers[command]._option_string_actions
        for prop in commands[command].properties():
            option = "--" + commands[command].renames.get(prop.identifier, prop.identifier).replace("_", "-")
            assert option in given, f"{command}: {prop.identifier} has no {option}"


def test_a_sphere_baked_from_the_sidebars_settings_is_the_operators_bake():
    sphere = scenes.uv_sphere()
    sphere.data.materials.append(scenes.material("Sidebar", ks=0.0))
    scenes.sun()
    scenes.select_only(sphere)
    settings = bpy.context.scene.shading_models
    settings.model, settings.attribute_name, settings.terms = "FLAT", "From sidebar", {"DIFFUSE"}
    log = draw("SHADING_MODELS_PT_sidebar", Context(scene=bpy.context.scene))
    passed = dict(entry for kind, entry in log if kind == "settings")["shading_models.bake"]
    assert bpy.ops.shading_models.bake(**passed) == {"FINISHED"}
    assert bpy.ops.shading_models.bake(model="FLAT", name="By hand", terms={"DIFFUSE"}) == {"FINISHED"}
    assert (scenes.colors(sphere.data, "From sidebar") == scenes.colors(sphere.data, "By hand")).all()
