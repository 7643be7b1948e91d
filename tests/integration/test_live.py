"""Live re-bake (addon/live.py): the chosen objects' colour attributes follow the scene.

Driven as Blender drives it, minus the event loop the bpy module does not have: a change
is made, ``view_layer.update()`` evaluates the depsgraph (which calls the
``depsgraph_update_post`` handler; the add-on's own properties call their ``update``),
and the timer's callback, ``live.tick``, is called by hand where Blender's timer would
call it (``bpy.app.timers`` never fires in the bpy module). Each re-bake is checked
against a fresh bake of the same object through ``bpy.ops.shading_models.bake``.
"""

import bpy
import numpy as np
import pytest

import scenes
from rna_values import other_value, settable
from scenes import attribute_snapshot, colors, select_only

LIVE_NAME = "Gouraud"  # the sidebar's default: model GOURAUD, empty name


@pytest.fixture
def live(installed):
    module = installed("addon.live")
    yield module
    module.stop()


def ball(name="Ball", **coefficients):
    obj = scenes.uv_sphere(name, segments=16, rings=8)
    obj.data.materials.append(scenes.material(f"{name} material", **coefficients))
    return obj


@pytest.fixture
def lit_ball():
    """A shiny sphere under a point light, seen by a camera (the specular term needs it)."""
    obj = ball(ka=0.1, kd=0.6, ks=0.5, shininess=20.0, diffuse_color=(0.8, 0.3, 0.2))
    light = scenes.point_light((2.0, -2.0, 3.0), intensity=1.5)
    camera = scenes.camera(location=(0, -6, 2))
    select_only(obj)
    return obj, light, camera


def turn_on(live):
    assert bpy.ops.shading_models.live(action="ON", in_background=True) == {"FINISHED"}
    session = live.session()
    assert session is not None and session.bakes == 1
    return session


def fresh(obj, name="Fresh") -> np.ndarray:
    """The same object baked through the operator, with the scene as it is now."""
    select_only(obj)
    assert bpy.ops.shading_models.bake(model="GOURAUD", name=name) == {"FINISHED"}
    return colors(obj.data, name)


def installed_handlers(live) -> list[str]:
    return [f"{kind}:{function.__name__}" for kind, function in live._HANDLERS if function in getattr(bpy.app.handlers, kind)]


LIVE_HANDLERS = ["depsgraph_update_post:on_depsgraph_update", "frame_change_post:on_frame_change"]


def test_off_by_default_and_refused_in_background_unless_asked(lit_ball, live):
    settings = bpy.context.scene.shading_models
    assert settings.live is False and live.session() is None
    assert bpy.app.background
    settings.live = True  # the sidebar's toggle, as a script would flip it
    assert settings.live is False and live.session() is None
    assert "background mode" in live.message() and "in_background=True" in live.message()
    assert installed_handlers(live) == []
    with pytest.raises(RuntimeError, match="background mode"):
        bpy.ops.shading_models.live(action="ON")
    assert LIVE_NAME not in lit_ball[0].data.color_attributes, "a refused start writes nothing"


def test_on_bakes_at_once_and_installs_its_handlers(lit_ball, live):
    obj = lit_ball[0]
    session = turn_on(live)
    assert bpy.context.scene.shading_models.live is True
    assert session.objects == ("Ball",)
    assert installed_handlers(live) == LIVE_HANDLERS
    assert live.on_load_pre in bpy.app.handlers.load_pre, "always there while the extension is enabled"
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def _kd(obj, light, camera):
    obj.active_material.shading_models.kd = 0.2


def _intensity(obj, light, camera):
    light.data.shading_models.intensity = 0.4


def _light_colour(obj, light, camera):
    light.data.color = (0.2, 0.9, 0.4)


def _light_moves(obj, light, camera):
    light.location = (-3.0, -1.0, 1.0)


def _camera_moves(obj, light, camera):
    camera.location = (5.0, 1.0, 0.5)


def _vertex_moves(obj, light, camera):
    facing = max(obj.data.vertices, key=lambda v: v.co.dot(light.location))  # a lit vertex, so it shows
    facing.co *= 1.3
    obj.data.update()


def _object_moves(obj, light, camera):
    obj.location = (0.5, 0.0, 0.0)


def _ambient(obj, light, camera):
    bpy.context.scene.shading_models.ambient_intensity = 3.0


def _model(obj, light, camera):
    bpy.context.scene.shading_models.model = "FLAT"


CHANGES = [_kd, _intensity, _light_colour, _light_moves, _camera_moves, _vertex_moves, _object_moves, _ambient]


@pytest.mark.parametrize("change", CHANGES, ids=lambda f: f.__name__.strip("_"))
def test_a_change_rebakes_once_to_what_a_fresh_bake_gives(lit_ball, live, change):
    obj = lit_ball[0]
    session = turn_on(live)
    before = colors(obj.data, LIVE_NAME)
    change(*lit_ball)
    scenes.update()  # the depsgraph is evaluated: the handler notes what changed
    assert session.dirty and bpy.app.timers.is_registered(live.tick), "noted, and one re-bake scheduled"
    assert session.bakes == 1, "noting does no work"
    live.tick()
    assert session.bakes == 2 and not session.dirty
    assert not bpy.app.timers.is_registered(live.tick)
    after = colors(obj.data, LIVE_NAME)
    assert np.abs(after - before).max() > 1e-3, "the change shows in the colours"
    np.testing.assert_array_equal(after, fresh(obj))


def test_a_light_added_or_removed_rebakes(lit_ball, live):
    obj = lit_ball[0]
    session = turn_on(live)
    scenes.point_light((-2.0, -2.0, 2.0), name="Second light", intensity=2.0)
    scenes.update()
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))
    live.tick()  # the fresh bake's write
    bpy.data.objects.remove(bpy.data.objects["Second light"])
    scenes.update()
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_a_light_inside_a_moved_collection_instance_rebakes(lit_ball, live):
    obj, light, _ = lit_ball
    lamps = bpy.data.collections.new("Lamps")
    bpy.context.scene.collection.objects.unlink(light)
    lamps.objects.link(light)
    instancer = bpy.data.objects.new("Lamp instance", None)
    instancer.instance_type, instancer.instance_collection = "COLLECTION", lamps
    bpy.context.scene.collection.objects.link(instancer)
    select_only(obj)
    session = turn_on(live)
    instancer.location = (-4.0, 0.0, 0.0)
    scenes.update()
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_a_light_moved_by_its_parent_rebakes(lit_ball, live):
    obj, light, _ = lit_ball
    rig = bpy.data.objects.new("Rig", None)
    bpy.context.scene.collection.objects.link(rig)
    light.parent = rig
    select_only(obj)
    session = turn_on(live)
    rig.rotation_euler.z = 1.2  # only the parent is touched
    scenes.update()
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_undo_brings_back_the_coefficient_and_live_rebakes_for_it(lit_ball, live, undo):
    obj = lit_ball[0]
    session = turn_on(live)
    undo.baseline()
    lit_ball[0].active_material.shading_models.kd = 0.05
    undo.push("kd 0.05")
    live.tick()
    darker = colors(obj.data, LIVE_NAME)
    undo.undo()  # back to kd 0.6: Python references die, names stay
    obj = bpy.data.objects["Ball"]
    assert obj.active_material.shading_models.kd == pytest.approx(0.6)
    scenes.update()
    assert session.dirty, "the undone state is a change"
    live.tick()
    after = colors(obj.data, LIVE_NAME)
    assert np.abs(after - darker).max() > 1e-3
    np.testing.assert_array_equal(after, fresh(obj))


def test_a_renamed_object_is_still_followed(lit_ball, live):
    session = turn_on(live)
    lit_ball[0].name = "Renamed"
    lit_ball[0].active_material.shading_models.ks = 0.9
    live.tick()
    assert live.session() is session and session.bakes == 2 and session.objects == ("Renamed",)
    np.testing.assert_array_equal(colors(lit_ball[0].data, LIVE_NAME), fresh(lit_ball[0]))


def test_a_renamed_object_is_still_followed_when_it_moves(lit_ball, live):
    """The handler compared names kept from the last re-bake: after a rename, moving the
    object was not noted and the colours stayed stale (a stranger's pass)."""
    obj = lit_ball[0]
    session = turn_on(live)
    obj.name = "Renamed"
    live.tick()  # the rename itself may or may not be a change; either way nothing is stale after
    obj.rotation_euler.z = 1.0
    scenes.update()
    assert session.dirty, "the renamed object's move is noted"
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


@pytest.mark.parametrize("renamed", ["view layer", "scene"])
def test_a_renamed_scene_or_view_layer_is_still_followed(lit_ball, live, renamed, capfd):
    """Compared by name, a renamed view layer made Live drop every change, and then say
    "the scene 'Scene' or its view layer 'ViewLayer' is gone" (a stranger's pass)."""
    obj, light, _ = lit_ball
    session = turn_on(live)
    if renamed == "scene":
        bpy.context.scene.name = "Shot 010"
    else:
        bpy.context.view_layer.name = "Beauty"
    assert bpy.context.scene.shading_models.live, "the sidebar's toggle still shows it on"
    light.location.x += 1.0
    scenes.update()
    assert session.dirty, "a change is still noted"
    live.tick()
    assert live.session() is session, live.message()
    assert "is gone" not in capfd.readouterr().out
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_an_object_whose_collection_is_excluded_turns_live_off_and_says_so(lit_ball, live):
    """Excluded from the view layer, the object kept Live on with nothing re-baked (a
    stranger's pass): the exclusion is noted, and the re-bake says why it cannot go on."""
    obj = lit_ball[0]
    holder = bpy.data.collections.new("Props")
    bpy.context.scene.collection.children.link(holder)
    for collection in obj.users_collection:
        collection.objects.unlink(obj)
    holder.objects.link(obj)
    select_only(obj)
    turn_on(live)
    bpy.context.view_layer.layer_collection.children["Props"].exclude = True
    scenes.update()
    live.tick()
    assert live.session() is None
    assert "'Ball' is not in the view layer 'ViewLayer' (its collection is excluded from it)" in live.message()


def test_a_model_change_rebakes_the_models_attribute(lit_ball, live):
    obj = lit_ball[0]
    session = turn_on(live)
    _model(*lit_ball)
    live.tick()
    assert session.bakes == 2
    select_only(obj)
    assert bpy.ops.shading_models.bake(model="FLAT", name="Fresh flat") == {"FINISHED"}
    np.testing.assert_array_equal(colors(obj.data, "Flat"), colors(obj.data, "Fresh flat"))


def test_many_changes_in_a_row_give_one_rebake_and_its_own_write_none(lit_ball, live):
    obj, light, _ = lit_ball
    session = turn_on(live)
    settings = obj.active_material.shading_models
    for step in range(30):  # a slider drag: a value and a depsgraph evaluation per mouse move
        settings.kd = 0.3 + step * 0.01
        light.location.x += 0.05
        scenes.update()
    assert bpy.app.timers.is_registered(live.tick) and session.bakes == 1, "nothing re-baked during the drag"
    live.tick()
    assert session.bakes == 2
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj, "Fresh"))
    # The fresh bake through the operator wrote to the mesh too: that is a change Live
    # re-bakes for. Its own write is not: after this re-bake, evaluating changes nothing.
    if session.dirty:
        live.tick()
    bakes = session.bakes
    for _ in range(3):
        scenes.update()
    assert not session.dirty and not bpy.app.timers.is_registered(live.tick), "its own write is not a change"
    live.tick()
    assert session.bakes == bakes, "nothing to re-bake"


def test_unrelated_changes_are_not_noted(lit_ball, live):
    session = turn_on(live)
    other = scenes.cube("Elsewhere", location=(5, 5, 0))
    scenes.update()
    live.tick()  # adding an object links it into a collection: that one is noted
    bakes = session.bakes
    other.location = (6, 6, 0)  # moving a mesh Live does not bake (no shadows: it changes nothing)
    other.select_set(True)  # selection
    scenes.update()
    assert not session.dirty and not bpy.app.timers.is_registered(live.tick)
    live.tick()
    assert session.bakes == bakes


def test_a_render_is_not_a_change(lit_ball, live, tmp_path):
    session = turn_on(live)
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.render.filepath = str(tmp_path / "render")
    live.tick()  # the render settings are a Scene update, not a change Live bakes for
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert not session.dirty and not bpy.app.timers.is_registered(live.tick)


def test_rebakes_push_no_undo_step(lit_ball, live, undo):
    undo.baseline()
    assert undo.call(bpy.ops.shading_models.live, action="ON", in_background=True) == {"FINISHED"}
    session = live.session()
    for value in (0.1, 0.5, 0.9):
        lit_ball[0].active_material.shading_models.kd = value
        scenes.update()
        live.tick()
    assert session.bakes == 4
    assert not undo.can_undo(), "neither turning Live on nor its re-bakes pushed an undo step"
    undo.call(bpy.ops.shading_models.bake, model="FLAT")  # the check can fail: a bake pushes one
    assert undo.can_undo()


def test_script_update_action_rebakes_what_changed(lit_ball, live):
    session = turn_on(live)
    assert bpy.ops.shading_models.live(action="UPDATE") == {"CANCELLED"}, "nothing changed"
    lit_ball[1].data.shading_models.intensity = 3.0
    assert bpy.ops.shading_models.live(action="UPDATE") == {"FINISHED"}
    assert session.bakes == 2
    np.testing.assert_array_equal(colors(lit_ball[0].data, LIVE_NAME), fresh(lit_ball[0]))
    bpy.data.objects.remove(lit_ball[0])
    lit_ball[1].data.shading_models.intensity = 1.0
    with pytest.raises(RuntimeError, match="Live turned off: the mesh object 'Ball' is gone"):
        bpy.ops.shading_models.live(action="UPDATE")
    with pytest.raises(RuntimeError, match=r"Live is off \(it turned off: the mesh object 'Ball' is gone\)"):  # and why
        bpy.ops.shading_models.live(action="UPDATE")
    assert bpy.ops.shading_models.live(action="OFF") == {"FINISHED"}
    with pytest.raises(RuntimeError, match="Live is off"):
        bpy.ops.shading_models.live(action="UPDATE")


def test_turning_it_off_removes_handlers_and_timer(lit_ball, live):
    obj = lit_ball[0]
    turn_on(live)
    obj.active_material.shading_models.kd = 0.1
    assert bpy.app.timers.is_registered(live.tick)
    baked = colors(obj.data, LIVE_NAME)
    bpy.context.scene.shading_models.live = False
    assert live.session() is None and bpy.context.scene.shading_models.live is False
    assert installed_handlers(live) == [] and not bpy.app.timers.is_registered(live.tick)
    assert live.message() is None, "turned off on purpose: no complaint"
    obj.active_material.shading_models.kd = 0.9
    scenes.update()
    live.tick()
    assert not bpy.app.timers.is_registered(live.tick)
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), baked)


def test_opening_a_file_turns_it_off(lit_ball, live, tmp_path):
    turn_on(live)
    path = tmp_path / "live.blend"
    assert bpy.ops.wm.save_as_mainfile(filepath=str(path)) == {"FINISHED"}
    assert live.session() is not None, "saving keeps it on"
    called = []

    @bpy.app.handlers.persistent
    def after_ours(*_args):
        called.append(live.session())

    bpy.app.handlers.load_pre.append(after_ours)  # another add-on's, after Live's
    try:
        assert bpy.ops.wm.open_mainfile(filepath=str(path)) == {"FINISHED"}
    finally:
        bpy.app.handlers.load_pre.remove(after_ours)
    assert called == [None], "the next load_pre handler still runs, after Live ended"
    assert live.session() is None and installed_handlers(live) == []
    assert bpy.context.scene.shading_models.live is False, "the file opens with Live off"
    assert live.on_load_pre in bpy.app.handlers.load_pre


def _deleted(objects):
    bpy.data.objects.remove(objects[0])
    return "is gone"


def _edit_mode(objects):
    select_only(objects[0])
    bpy.ops.object.mode_set(mode="EDIT")
    return "Edit Mode"


def _now_shared(objects):
    objects[1].data = objects[0].data
    return "share the mesh"


@pytest.mark.parametrize("failure", [_deleted, _edit_mode, _now_shared], ids=lambda f: f.__name__.strip("_"))
def test_a_failing_rebake_turns_it_off_with_its_message(lit_ball, live, capfd, failure):
    second = ball("Second")
    second.location = (3, 0, 0)
    select_only(lit_ball[0], second)
    turn_on(live)
    kept = {o.data.name: colors(o.data, LIVE_NAME) for o in (lit_ball[0], second)}
    expected = failure([lit_ball[0], second])
    scenes.update()
    lit_ball[1].data.shading_models.intensity = 2.0  # whatever is noted, the re-bake meets the failure
    capfd.readouterr()
    live.tick()
    assert live.session() is None, "Live turned itself off"
    assert expected in live.message()
    assert installed_handlers(live) == [] and not bpy.app.timers.is_registered(live.tick)
    printed = capfd.readouterr().out
    assert printed.count("Live turned off") == 1 and expected in printed, "said once"
    if bpy.context.mode == "EDIT_MESH":
        bpy.ops.object.mode_set(mode="OBJECT")
    for name, values in kept.items():  # a failed re-bake writes nothing
        np.testing.assert_array_equal(colors(bpy.data.meshes[name], LIVE_NAME), values)


def test_the_sidebar_shows_the_toggle_what_it_bakes_and_why_it_stopped(lit_ball, live):
    from panel_draw import Context, draw

    context = Context(scene=bpy.context.scene)
    log = draw("SHADING_MODELS_PT_sidebar", context)
    assert ("prop", "live") in log
    assert not [text for kind, text in log if kind == "label" and text.startswith("Live")], "off: nothing said"
    turn_on(live)
    assert ("label", "Live: Ball") in draw("SHADING_MODELS_PT_sidebar", context)
    bpy.data.objects.remove(lit_ball[0])
    scenes.update()
    live.tick()
    assert ("label", "the mesh object 'Ball' is gone") in draw("SHADING_MODELS_PT_sidebar", context)


# --- nothing written unasked, and every input followed ---------------------------------------


def test_live_writes_only_the_meshes_selected_when_it_was_turned_on(lit_ball, live):
    # A visible mesh that was not selected keeps every byte of its attributes, whatever is
    # selected later (issue "Nothing lost III", item 4).
    obj = lit_ball[0]
    bystander = ball("Bystander")
    bystander.location = (3.0, 0.0, 0.0)
    select_only(obj)
    scenes.update()
    assert bystander.visible_get() and not bystander.select_get()
    untouched = attribute_snapshot(bystander.data)
    session = turn_on(live)
    obj.active_material.shading_models.kd = 0.3
    bystander.active_material.shading_models.kd = 0.2
    live.tick()
    select_only(bystander)  # selected now: still not Live's
    lit_ball[1].data.shading_models.intensity = 2.5
    live.tick()
    assert session.bakes == 3 and session.objects == ("Ball",)
    assert attribute_snapshot(bystander.data) == untouched
    assert LIVE_NAME not in bystander.data.color_attributes
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_live_follows_the_frame_when_a_light_is_animated(lit_ball, live):
    obj, light, _ = lit_ball
    scene = bpy.context.scene
    light.location = (2.0, -2.0, 3.0)
    light.keyframe_insert("location", frame=1)
    light.location = (-3.0, -1.0, 0.5)
    light.keyframe_insert("location", frame=20)
    scene.frame_set(1)
    session = turn_on(live)
    at_first = colors(obj.data, LIVE_NAME).copy()
    scene.frame_set(12)  # what playback does every frame
    assert session.dirty, "the frame change is noted"
    assert bpy.ops.shading_models.live(action="UPDATE") == {"FINISHED"}
    after = colors(obj.data, LIVE_NAME).copy()
    assert np.abs(after - at_first).max() > 0.05
    np.testing.assert_array_equal(after, fresh(obj))
    live.tick()  # the fresh bake's write
    scene.frame_current = 18  # set without frame_set: the next evaluation sees it
    scenes.update()
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_live_follows_the_frame_when_a_coefficient_is_animated(lit_ball, live):
    obj = lit_ball[0]
    settings = obj.active_material.shading_models
    scene = bpy.context.scene
    settings.ks = 0.0
    settings.keyframe_insert("ks", frame=1)
    settings.ks = 1.0
    settings.keyframe_insert("ks", frame=10)
    scene.frame_set(1)
    session = turn_on(live)
    scene.frame_set(10)
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))


def test_a_frame_that_changes_nothing_live_reads_is_not_noted(lit_ball, live):
    other = scenes.cube("Animated elsewhere", location=(6, 0, 0))
    other.keyframe_insert("location", frame=1)
    other.location = (8, 0, 0)
    other.keyframe_insert("location", frame=10)
    select_only(lit_ball[0])
    session = turn_on(live)
    live.tick()
    bakes = session.bakes
    bpy.context.scene.frame_set(5)
    assert not session.dirty
    assert session.bakes == bakes


# The add-on's own settings that do not change a colour bake, and why: a new property is
# either a Live input (it has Live's update and re-bakes) or named here.
NOT_LIVE_INPUTS = {
    "ShadingModelsScene": {
        "target": "the sidebar's bake target; Live bakes colour attributes",
        "fast_phong_tolerance": "Fast Phong is Gouraud on colour attributes: the tolerance changes nothing there",
        "preview_material": "Live never links the preview material (a one-off of Bake Shading)",
        "lights_used": "what the last bake said, not a bake input",
        "live": "the toggle itself",
    },
    "ShadingModelsMaterial": {},
    "ShadingModelsLight": {},
}


def settings_owners(obj, light):
    return {"ShadingModelsScene": bpy.context.scene.shading_models,
            "ShadingModelsMaterial": obj.active_material.shading_models,
            "ShadingModelsLight": light.data.shading_models}


def fresh_like_live(live, obj) -> dict:
    """The bake Live keeps current, made now by the operator: {attribute: colours}."""
    options = live.options(bpy.context.scene)
    names = live.attribute.attribute_names(options) if hasattr(live, "attribute") else None
    kwargs = {f: getattr(options, f) for f in ("model", "normal_source", "weighting", "respect_sharp", "light_only",
                                               "scale", "color_type", "split_terms")}
    kwargs["terms"] = set(options.terms)
    select_only(obj)
    assert bpy.ops.shading_models.bake(name="Fresh live", **kwargs) == {"FINISHED"}
    baked = {}
    for name in names:
        fresh_name = "Fresh live" + name[len(options.output_name):]
        baked[name] = colors(obj.data, fresh_name).copy()
        obj.data.color_attributes.remove(obj.data.color_attributes[fresh_name])
    return baked


def test_every_setting_of_the_add_on_that_changes_the_bake_rebakes_it(lit_ball, live, installed):
    # Derived from the properties: every one either re-bakes (and the re-bake is what a bake
    # now gives) or is named in NOT_LIVE_INPUTS with its reason (issue 21, item 9).
    obj, light, _ = lit_ball
    live.attribute = installed("addon.targets.attribute")
    session = turn_on(live)
    checked = []
    for owner_name, settings in settings_owners(obj, light).items():
        for prop in settings.bl_rna.properties:
            if prop.identifier in ("rna_type", "name", "live") or not settable(prop):  # not the toggle itself
                continue
            if prop.identifier == "diffuse_source":  # Cycles Albedo would run Cycles: Custom is another source
                value = "CUSTOM"
            else:
                value = other_value(prop, getattr(settings, prop.identifier))
            bakes = session.bakes
            setattr(settings, prop.identifier, value)
            scenes.update()
            live.tick()
            if prop.identifier in NOT_LIVE_INPUTS[owner_name]:
                assert session.bakes == bakes, f"{owner_name}.{prop.identifier} re-baked, but is not a Live input"
                continue
            assert session.bakes == bakes + 1, f"{owner_name}.{prop.identifier} changed and Live did not re-bake"
            for name, expected in fresh_like_live(live, obj).items():
                np.testing.assert_array_equal(colors(obj.data, name), expected, err_msg=f"{owner_name}.{prop.identifier}")
            live.tick()  # the fresh bake's own writes
            checked.append(prop.identifier)
    for expected in ("ka", "kd", "ks", "shininess", "diffuse_color", "specular_color", "diffuse_source",
                     "specular_model", "intensity", "ambient_color", "ambient_intensity", "attenuation", "model",
                     "terms", "split_terms", "scale", "normal_source"):
        assert expected in checked
    assert live.session() is session, "Live stayed on through every change"


def test_every_setting_of_a_light_is_noted_and_rebaked(lit_ball, live):
    # Blender's own light settings (colour, type, spot size and blend, …): each change is a
    # depsgraph update of the light, which Live follows; the re-bake is what a bake now gives.
    obj, light, _ = lit_ball
    light.data.type = "SPOT"
    light.rotation_euler = (0.6, 0.0, 0.8)
    session = turn_on(live)
    changed = 0
    of_every_id = {p.identifier for p in bpy.types.ID.bl_rna.properties}  # a fake user, a name: no light setting
    for prop in light.data.bl_rna.properties:
        if prop.identifier in of_every_id or not settable(prop) or prop.identifier == "type":
            continue
        before = getattr(light.data, prop.identifier)
        before = tuple(before) if getattr(prop, "array_length", 0) else before
        try:
            setattr(light.data, prop.identifier, other_value(prop, before))
        except (TypeError, ValueError, AttributeError):
            continue  # not settable in this state
        after = getattr(light.data, prop.identifier)
        if (tuple(after) if getattr(prop, "array_length", 0) else after) == before:
            continue  # a setter that keeps its value (Light.use_nodes is always True in Blender 5.3)
        scenes.update()
        assert session.dirty, f"Light.{prop.identifier} changed and Live did not note it"
        live.tick()
        np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj), err_msg=prop.identifier)
        live.tick()
        changed += 1
    assert changed > 20
    for kind in ("SUN", "AREA", "POINT"):
        light.data.type = kind
        scenes.update()
        assert session.dirty, kind
        live.tick()
        np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj), err_msg=kind)
        live.tick()


def test_a_base_colour_change_in_the_node_tree_rebakes(lit_ball, live):
    obj = lit_ball[0]
    material = obj.active_material
    material.shading_models.diffuse_source = "BASE_COLOR"
    if material.node_tree is None:  # Blender 4.5's new materials have no nodes
        material.use_nodes = True
    principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    session = turn_on(live)
    principled.inputs["Base Color"].default_value = (0.1, 0.7, 0.2, 1.0)
    scenes.update()
    assert session.dirty
    live.tick()
    np.testing.assert_array_equal(colors(obj.data, LIVE_NAME), fresh(obj))
