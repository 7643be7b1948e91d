"""``shading_models.remove_preview``: take the bake preview material off the selected objects."""

from __future__ import annotations

import bpy

from ..addon.blender.preview_slots import remove_preview, shows_preview
from ..addon.targets.base import plural
from .common import allowed, selected_meshes, selected_objects


def poll_showing_preview(cls, context) -> bool:
    """``poll``: a selected object shows the bake preview material, in Object Mode (the
    reason given is the true one: in Edit Mode it said no object showed the preview)."""
    if not any(shows_preview(obj) for obj in selected_objects(context)):
        return allowed(cls, "No selected object shows the bake preview material")
    if context.mode != "OBJECT":
        return allowed(cls, "Material slots change in Object Mode: leave the current mode first")
    return allowed(cls, None)


class SHADING_MODELS_OT_remove_preview(bpy.types.Operator):
    """Show the selected objects' own materials again: each material slot gets back the link and material it had before the bake preview"""

    bl_idname = "shading_models.remove_preview"
    bl_label = "Remove Preview Material"
    bl_options = {"REGISTER", "UNDO"}
    poll = classmethod(poll_showing_preview)

    def execute(self, context):
        restored = []
        for obj in selected_meshes(self, context):
            removed, warnings = remove_preview(obj)
            for warning in warnings:
                self.report({"WARNING"}, warning)
            if removed:
                restored.append(obj.name)
        if not restored:
            self.report({"WARNING"}, "No selected object shows the bake preview material")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Own materials shown again on {plural(len(restored), 'object')}: {', '.join(restored)}")
        return {"FINISHED"}
