"""``shading_models.live``: Live re-bake on, off, or now (scripts; the sidebar has its toggle)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty

from ..addon import live
from ..addon.errors import BakeError
from ..addon.targets.base import plural

ACTIONS = [
    ("ON", "On", "Bake the selected meshes now and keep them baked while the scene changes"),
    ("OFF", "Off", "Stop re-baking"),
    ("UPDATE", "Update", "Re-bake now what changed since the last re-bake (what the timer does; for scripts)"),
]


class SHADING_MODELS_OT_live(bpy.types.Operator):
    """Turn Live re-bake on or off for the selected meshes, or re-bake what changed now"""

    bl_idname = "shading_models.live"
    bl_label = "Live Re-bake"
    bl_options = {"REGISTER"}  # no UNDO: turning Live on or off changes no data to undo

    action: EnumProperty(name="Action", items=ACTIONS, default="ON")
    in_background: BoolProperty(
        name="In Background",
        description="Allow Live in background mode (scripts), where it otherwise stays off as nothing is seen",
        default=False, options={"SKIP_SAVE"},
    )

    def execute(self, context):
        if self.action == "OFF":
            live.stop()
            return {"FINISHED"}
        if self.action == "UPDATE":
            session = live.session()
            if session is None:
                reason = live.message()
                self.report({"ERROR"}, f"Live is off (it turned off: {reason})" if reason else "Live is off")
                return {"CANCELLED"}
            bakes = session.bakes
            live.tick()
            if live.session() is None:  # the re-bake failed and turned Live off
                self.report({"ERROR"}, f"Live turned off: {live.message()}")
                return {"CANCELLED"}
            return {"FINISHED"} if session.bakes > bakes else {"CANCELLED"}
        try:
            session = live.start(context, self.in_background)
        except BakeError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        names = ", ".join(repr(n) for n in session.objects)
        self.report({"INFO"}, f"Live: re-baking {plural(len(session.objects), 'object')} ({names}) as they change")
        return {"FINISHED"}
