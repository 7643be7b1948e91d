"""Disabling the extension removes everything ``register()`` added; enabling it brings it all back.

What to look for is derived, not listed: the Blender classes the installed add-on's modules
define (every ``bpy.types`` subclass whose module is in the add-on's package), the
``CLASSES`` tuples its modules register, the RNA properties it adds to any Blender type,
its operators, its command-line command and the application handlers. A class, property
or command added later is covered without editing this file.
"""

import sys

import bpy
import pytest

MODULE = "bl_ext.user_default.shading_models"
COMMAND = "shading_models"  # the id `blender --command shading_models` takes (docs/batch.md)
DUPLICATE = "registered duplicate command"


def _subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _subclasses(sub)


def addon_modules() -> list:
    return [module for name, module in sorted(sys.modules.items()) if name == MODULE or name.startswith(MODULE + ".")]


def defined_classes() -> set:
    """Every Blender (RNA) class defined in one of the add-on's modules."""
    names = {module.__name__ for module in addon_modules()}
    return {cls for cls in _subclasses(bpy.types.bpy_struct) if cls.__module__ in names}


def listed_classes() -> set:
    """The classes the add-on's modules hand to Blender: their ``CLASSES`` tuples."""
    return {cls for module in addon_modules() for cls in getattr(module, "CLASSES", ())}


def blender_types():
    for name in dir(bpy.types):
        cls = getattr(bpy.types, name, None)
        rna = getattr(cls, "bl_rna", None)
        if rna is not None:
            yield name, cls, rna


def added_properties() -> set[tuple[str, str]]:
    """(Blender type, property) for every RNA property whose type is one of the add-on's groups."""
    groups = {cls.__name__ for cls in defined_classes() if issubclass(cls, bpy.types.PropertyGroup)}
    found = set()
    for name, _, rna in blender_types():
        if name in groups:
            continue
        for prop in rna.properties:
            fixed = getattr(prop, "fixed_type", None)
            if prop.type == "POINTER" and fixed is not None and fixed.identifier in groups:
                found.add((name, prop.identifier))
    return found


def command_registered(capfd) -> bool:
    """Whether a command named COMMAND exists: Blender warns when a second one is registered."""
    capfd.readouterr()
    probe = bpy.utils.register_cli_command(COMMAND, lambda argv: 0)
    bpy.utils.unregister_cli_command(probe)
    return DUPLICATE in capfd.readouterr().err


def handler_lists() -> dict[str, list]:
    return {name: getattr(bpy.app.handlers, name) for name in dir(bpy.app.handlers)
            if not name.startswith("_") and isinstance(getattr(bpy.app.handlers, name), list)}


def handler_counts() -> dict[str, int]:
    return {name: len(handlers) for name, handlers in handler_lists().items()}


def our_handlers() -> list[str]:
    """``list:function`` for every application handler defined in the add-on's modules."""
    names = {module.__name__ for module in addon_modules()}
    return sorted(f"{kind}:{h.__name__}" for kind, handlers in handler_lists().items() for h in handlers
                  if getattr(h, "__module__", None) in names)


def state(capfd) -> dict:
    """Everything the extension adds to Blender, as seen from outside."""
    classes = [cls.__name__ for cls in defined_classes()]
    return {
        "registered classes": sorted(cls.__name__ for cls in defined_classes() if cls.is_registered),
        "in bpy.types": sorted(name for name in classes if hasattr(bpy.types, name)),  # not property groups
        "operators": sorted(dir(bpy.ops.shading_models)),
        "properties": sorted(added_properties()),
        "command": command_registered(capfd),
        "handlers": handler_counts(),
        "our handlers": our_handlers(),
        "enabled": MODULE in bpy.context.preferences.addons,
    }


@pytest.fixture
def enabled_state(capfd, addon_module):
    yield state(capfd)
    if MODULE not in bpy.context.preferences.addons:  # a failed assertion must not leave it off
        bpy.ops.preferences.addon_enable(module=MODULE)


def test_what_register_adds_is_found_by_this_test(enabled_state):
    # The derivation itself is checked first, so an empty or partial list cannot pass below.
    assert listed_classes() and listed_classes() == defined_classes(), "every class the add-on defines is in a CLASSES tuple"
    assert set(enabled_state["registered classes"]) == {cls.__name__ for cls in defined_classes()}
    # Blender lists operators and panels in bpy.types by class name, property groups not.
    assert enabled_state["in bpy.types"] == sorted(
        cls.__name__ for cls in defined_classes() if not issubclass(cls, bpy.types.PropertyGroup)
    )
    for kind in (bpy.types.Operator, bpy.types.Panel, bpy.types.PropertyGroup):
        assert any(issubclass(cls, kind) for cls in defined_classes()), f"no {kind.__name__} found"
    assert {"bake", "preview", "export_image", "recompute_normals", "diffuse_from_base"} <= set(enabled_state["operators"])
    operator_classes = {cls.bl_idname for cls in defined_classes() if issubclass(cls, bpy.types.Operator)}
    assert {f"shading_models.{name}" for name in enabled_state["operators"]} == operator_classes
    assert {("Material", "shading_models"), ("Light", "shading_models"), ("Scene", "shading_models")} <= set(
        enabled_state["properties"]
    )
    assert enabled_state["command"] is True
    # Live's load_pre handler only ends a session; its depsgraph handler is there while Live is on.
    assert enabled_state["our handlers"] == [
        "load_post:clear_raster_cache", "load_pre:on_load_pre", "save_pre:pack_bakes_before_saving"
    ]
    assert enabled_state["enabled"] is True


def test_disable_removes_everything_and_enable_brings_it_back(enabled_state, capfd):
    light = bpy.data.lights.new("Kept", "POINT")
    light.shading_models.intensity = 2.5

    assert bpy.ops.preferences.addon_disable(module=MODULE) == {"FINISHED"}
    disabled = state(capfd)
    assert disabled["registered classes"] == [] and disabled["in bpy.types"] == []
    assert disabled["operators"] == []
    assert disabled["properties"] == []
    for owner in (bpy.types.Material, bpy.types.Light, bpy.types.Scene):
        assert not hasattr(owner, "shading_models") and "shading_models" not in owner.bl_rna.properties
    assert disabled["command"] is False, "the command-line command is unregistered"
    assert disabled["our handlers"] == [], "every handler the add-on added is removed"
    removed = len(enabled_state["our handlers"])
    assert sum(disabled["handlers"].values()) == sum(enabled_state["handlers"].values()) - removed, "no other handler leaked"
    assert disabled["enabled"] is False

    assert bpy.ops.preferences.addon_enable(module=MODULE) == {"FINISHED"}
    again = state(capfd)
    assert again == enabled_state
    assert bpy.data.lights["Kept"].shading_models.intensity == 2.5, "settings stored on data survive"
    bpy.ops.mesh.primitive_cube_add()
    assert bpy.ops.shading_models.bake(model="FLAT") == {"FINISHED"}, "the operators work again"
    assert "Flat" in bpy.context.object.data.color_attributes


def test_disable_and_enable_twice_leave_the_same_state(enabled_state, capfd):
    for _ in range(2):
        assert bpy.ops.preferences.addon_disable(module=MODULE) == {"FINISHED"}
        assert bpy.ops.preferences.addon_enable(module=MODULE) == {"FINISHED"}
        assert state(capfd) == enabled_state


def test_disable_while_live_is_on_removes_its_handlers_and_timer(enabled_state, capfd, installed):
    live = installed("addon.live")
    bpy.ops.mesh.primitive_cube_add()
    assert bpy.ops.shading_models.live(action="ON", in_background=True) == {"FINISHED"}
    bpy.context.object.active_material = bpy.data.materials.new("Coefficients")
    bpy.context.object.active_material.shading_models.kd = 0.3  # a re-bake waits on the timer
    tick = live.tick
    assert bpy.app.timers.is_registered(tick)
    on = state(capfd)
    live_handlers = [f"{kind}:{function.__name__}" for kind, function in live._HANDLERS]
    assert on["our handlers"] == sorted(enabled_state["our handlers"] + live_handlers), (
        "Live's handlers are found by this test while it is on"
    )

    assert bpy.ops.preferences.addon_disable(module=MODULE) == {"FINISHED"}
    disabled = state(capfd)
    assert disabled["our handlers"] == [] and not bpy.app.timers.is_registered(tick)
    assert sum(disabled["handlers"].values()) == sum(on["handlers"].values()) - len(on["our handlers"])
    assert bpy.ops.preferences.addon_enable(module=MODULE) == {"FINISHED"}
    assert state(capfd) == enabled_state, "enabled again, Live is off"
    assert bpy.context.scene.shading_models.live is False
