"""``shading_models.preview``: the four models side by side, through the scene camera."""

from __future__ import annotations

import traceback

import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty

from ..addon import properties
from ..addon.bake import BakeError, BakeOptions, mesh_objects
from ..addon.blender import files, images
from ..addon.blender.lights import read_lighting
from ..addon.preview import PREVIEW_IMAGE, render_preview
from .common import object_mode, poll_selected_meshes, selected_objects

EXTRA_ITEMS = [
    ("DIFFERENCE", "Phong − Gouraud", "Where Gouraud misses Phong's highlights: |Phong − Gouraud| as a heat map"),
    ("FAST_PHONG_ERROR", "Fast Phong Error", "How far fast Phong is from Phong, as a heat map with its scale"),
    ("MACH_BANDS", "Mach Bands", "The jump of the intensity gradient across edges (|∇²I| of Gouraud), which the eye exaggerates"),
]


class SHADING_MODELS_OT_preview(bpy.types.Operator):
    """Render the selected objects from the scene camera with each shading model, side by side, in one image"""

    bl_idname = "shading_models.preview"
    bl_label = "Preview Models"
    bl_options = {"REGISTER"}  # makes an image only: nothing of the scene to undo

    resolution: IntProperty(
        name="Resolution", description="Width of each tile (the height follows the render's aspect)",
        default=512, min=64, max=4096, soft_max=1024, subtype="PIXEL",
    )
    models: EnumProperty(
        name="Models", description="Models to show", items=properties.MODEL_ITEMS, options={"ENUM_FLAG"},
        default={"FLAT", "GOURAUD", "PHONG", "FAST_PHONG"},
    )
    extras: EnumProperty(name="Extras", description="Difference maps to add", items=EXTRA_ITEMS, options={"ENUM_FLAG"}, default=set())
    normal_source: properties.normal_source_property("Which vertex normals to shade with")
    weighting: properties.weighting_property()
    filepath: StringProperty(
        name="File", description="Also save the sheet here (.exr, .png, .tif; '//' is relative to the .blend)",
        default="", subtype="FILE_PATH", options={"PATH_SUPPORTS_BLEND_RELATIVE"},
    )

    @classmethod
    def poll(cls, context):
        return poll_selected_meshes(cls, context)

    def execute(self, context):
        if not self.models and not self.extras:
            self.report({"ERROR"}, "Choose at least one model or extra to show")
            return {"CANCELLED"}
        meshes, others = mesh_objects(selected_objects(context))
        if others:
            self.report({"WARNING"}, f"Skipped objects that are not meshes: {', '.join(others)}")
        options = BakeOptions(normal_source=self.normal_source, weighting=self.weighting)
        try:
            if self.filepath:
                images.check_output(self.filepath, options)
            with object_mode(context):
                depsgraph = context.evaluated_depsgraph_get()
                lighting = read_lighting(context.scene, context.view_layer, depsgraph)
                preview = render_preview(
                    meshes, depsgraph, context.scene, lighting, self.models, self.extras, self.resolution, options
                )
        except BakeError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        except Exception as error:  # keep Blender running; say what failed
            traceback.print_exc()
            self.report({"ERROR"}, f"Preview failed: {type(error).__name__}: {error}")
            return {"CANCELLED"}
        for message in lighting.warnings:
            self.report({"WARNING"}, message)
        height, width = preview.sheet.shape[:2]
        image = images.target_image(PREVIEW_IMAGE, width, height, True)
        images.write_image(image, preview.sheet.reshape(-1, 4), True)
        self.show(context, image)
        saved = ""
        if self.filepath:
            try:
                saved = str(files.save_pixels(preview.sheet, bpy.path.abspath(self.filepath)))
            except (OSError, ValueError) as error:
                self.report({"ERROR"}, str(error))
                return {"CANCELLED"}
        total = sum(preview.seconds.values())
        self.report(
            {"INFO"},
            f"Preview of {len(self.models)} model(s) at {preview.size[0]}×{preview.size[1]} in {total:.2f} s "
            f"→ image '{image.name}'" + (f", saved {saved}" if saved else ""),
        )
        return {"FINISHED"}

    @staticmethod
    def show(context, image) -> None:
        """Put the sheet in an Image Editor, when the UI has one."""
        screen = getattr(context, "screen", None)
        for area in screen.areas if screen is not None else ():
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = image
                area.tag_redraw()
                return
