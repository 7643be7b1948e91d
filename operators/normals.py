"""``shading_models.recompute_normals``: face-averaged vertex normals as custom normals."""

from __future__ import annotations

import bpy

from ..addon import properties
from ..addon.custom_normals import later_normal_modifiers, recompute_object_normals
from ..addon.errors import BakeError
from ..addon.surface import check_single_users
from ..addon.targets.base import plural
from .common import Progress, object_mode, poll_selected_meshes, selected_meshes


class SHADING_MODELS_OT_recompute_normals(bpy.types.Operator):
    """Recompute vertex normals by averaging the normals of the faces around each vertex, and store them as custom normals"""

    bl_idname = "shading_models.recompute_normals"
    bl_label = "Recompute Normals"
    bl_options = {"REGISTER", "UNDO"}

    weighting: properties.weighting_property("How faces are weighted when averaging")

    @classmethod
    def poll(cls, context):
        return poll_selected_meshes(cls, context)

    def execute(self, context):
        meshes = selected_meshes(self, context)
        try:
            check_single_users(meshes, "set of custom normals")
        except BakeError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        done, vertices, failed = 0, 0, []
        with object_mode(context):
            progress = Progress(context, len(meshes), "recomputing normals of")
            try:
                for index, obj in enumerate(meshes):
                    progress.step(index, obj.name)
                    try:
                        vertices += recompute_object_normals(obj, self.weighting)
                        done += 1
                    except BakeError as error:
                        failed.append(str(error))
            finally:
                progress.end()
        for message in failed:
            self.report({"ERROR"}, message)
        if not done:
            return {"CANCELLED"}
        for obj in meshes:
            later = later_normal_modifiers(obj)
            if later:
                self.report({"WARNING"}, (
                    f"'{obj.name}': the modifier{'s' if len(later) > 1 else ''} {', '.join(repr(n) for n in later)} "
                    f"change{'' if len(later) > 1 else 's'} the normals after these custom normals (Smooth by Angle "
                    "splits them at its sharp edges), "
                    "so the viewport, renders and exports show theirs there: apply or disable "
                    f"{'them' if len(later) > 1 else 'it'} to see these"
                ))
        self.report(
            {"INFO"},
            f"Recomputed normals of {plural(done, 'mesh', 'meshes')} ({plural(vertices, 'vertex', 'vertices')}), "
            f"{self.weighting.lower()} weighting",
        )
        return {"FINISHED"}
