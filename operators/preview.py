"""``shading_models.preview``: the four models side by side, through the scene camera."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, IntProperty

from ..addon import properties
from ..addon.properties import option_default
from ..addon.targets import preview
from .common import make_options, poll_selected_meshes, run_target


class SHADING_MODELS_OT_preview(bpy.types.Operator):
    """Render the selected objects from the scene camera with each shading model, side by side, in one image"""

    bl_idname = "shading_models.preview"
    bl_label = "Preview Models"
    bl_options = {"REGISTER"}  # makes an image only: nothing of the scene to undo

    resolution: IntProperty(
        name="Resolution", description="Width of each tile (the height follows the render's aspect)",
        default=option_default(preview.PreviewOptions, "resolution"), min=64, max=4096, soft_max=1024, subtype="PIXEL",
    )
    models: EnumProperty(
        name="Models", description="Models to show", items=properties.MODEL_ITEMS, options={"ENUM_FLAG"},
        default=set(option_default(preview.PreviewOptions, "models")),
    )
    extras: EnumProperty(
        name="Extras", description="Difference maps to add", items=properties.EXTRA_ITEMS, options={"ENUM_FLAG"},
        default=set(option_default(preview.PreviewOptions, "extras")),
    )
    samples: EnumProperty(
        name="Samples", description="Samples per pixel, on a rotated grid: silhouettes and edges are antialiased",
        items=properties.SAMPLES_ITEMS, default=str(option_default(preview.PreviewOptions, "samples")),
    )
    framing: EnumProperty(
        name="Framing", description="What each tile shows", items=properties.FRAMING_ITEMS,
        default=option_default(preview.PreviewOptions, "framing"),
    )
    normal_source: properties.normal_source_property("Which vertex normals to shade with")
    weighting: properties.weighting_property()
    respect_sharp: properties.respect_sharp_property()
    light_only: properties.light_only_property()
    threads: properties.threads_property()
    fast_phong_tolerance: properties.fast_phong_tolerance_property()
    terms: properties.terms_property()
    split_terms: properties.split_terms_property()
    shadows: properties.shadows_property()
    ambient_occlusion: properties.ambient_occlusion_property()
    ao_samples: properties.ao_samples_property()
    ao_distance: properties.ao_distance_property()
    filepath: properties.file_property("Also save the sheet here (.exr, .png, .tif; '//' is relative to the .blend)")

    @classmethod
    def poll(cls, context):
        return poll_selected_meshes(cls, context)

    def execute(self, context):
        options = make_options(self, preview.TARGET)
        if options is None:
            return {"CANCELLED"}
        result = run_target(self, context, preview.TARGET, options)
        if result == {"FINISHED"}:
            self.show(context, bpy.data.images[preview.PREVIEW_IMAGE])
        return result

    @staticmethod
    def show(context, image) -> None:
        """Put the sheet in an Image Editor, when the UI has one."""
        screen = getattr(context, "screen", None)
        for area in screen.areas if screen is not None else ():
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = image
                area.tag_redraw()
                return
