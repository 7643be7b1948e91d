"""``shading_models.bake``: bake a shading model's illumination into the selected meshes."""

from __future__ import annotations

import time
import traceback

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..addon import properties
from ..addon.bake import DEFAULT_NAMES, BakeError, BakeOptions, bake_object, mesh_objects
from ..addon.bake_image import bake_images, iter_bake_images
from ..addon.blender.images import save_image
from ..addon.blender.lights import read_lighting
from .common import Progress, object_mode, plural, poll_selected_meshes, selected_objects

FILE_DEPTH_ITEMS = [
    ("DEFAULT", "Default", "EXR half float; PNG and TIFF 8-bit"),
    ("HALF", "Half", "EXR: 16-bit float"),
    ("FLOAT", "Float", "EXR or TIFF: 32-bit float"),
    ("8", "8-bit", "PNG or TIFF: 8 bits per channel, sRGB-encoded"),
    ("16", "16-bit", "PNG or TIFF: 16 bits per channel, sRGB-encoded"),
]


class SHADING_MODELS_OT_bake(bpy.types.Operator):
    """Bake the add-on's own illumination (flat, Gouraud, Phong, fast Phong) into the selected meshes"""

    bl_idname = "shading_models.bake"
    bl_label = "Bake Shading"
    bl_options = {"REGISTER", "UNDO"}

    model: properties.model_property()
    target: properties.target_property()
    name: StringProperty(
        name="Name", description="Colour attribute or image to write; empty uses the model's name (e.g. 'Gouraud')", default=""
    )
    normal_source: properties.normal_source_property()
    weighting: properties.weighting_property()
    color_type: properties.color_type_property()
    preview_material: BoolProperty(
        name="Preview Material",
        description=(
            "Show the bake in Material Preview and renders: the object's material slots are linked to an "
            "emission material reading the colour attribute or image (the mesh keeps its own materials)"
        ),
        default=False,
    )
    resolution: IntProperty(
        name="Resolution", description="Width and height of the image", default=1024, min=64, max=16384, soft_max=8192,
        subtype="PIXEL",
    )
    width: IntProperty(
        name="Width", description="Image width; 0 uses the resolution", default=0, min=0, max=16384, subtype="PIXEL",
    )
    height: IntProperty(
        name="Height", description="Image height; 0 uses the resolution", default=0, min=0, max=16384, subtype="PIXEL",
    )
    margin: IntProperty(
        name="Margin", description="Texels by which colours extend past the UV islands, so seams survive filtering",
        default=16, min=0, soft_max=64, max=1024, subtype="PIXEL",
    )
    uv_map: StringProperty(name="UV Map", description="UV map to bake through; empty uses the active render UV map", default="")
    float_image: BoolProperty(
        name="Float Image", description="32-bit float linear image (off: 8-bit sRGB-encoded)", default=True,
    )
    filepath: StringProperty(
        name="File", description=(
            "Also save the image here (.exr, .png, .tif; '//' is relative to the .blend; {object} and {model} are "
            "filled in); an existing file is replaced"
        ),
        default="", subtype="FILE_PATH", options={"PATH_SUPPORTS_BLEND_RELATIVE"},
    )
    file_depth: EnumProperty(name="File Depth", description="Bit depth of the saved file", items=FILE_DEPTH_ITEMS, default="DEFAULT")
    shared: BoolProperty(
        name="Shared Image", description="Bake all selected objects into one image (they must share one UV layout)",
        default=False,
    )

    @classmethod
    def poll(cls, context):
        return poll_selected_meshes(cls, context)

    def bake_options(self) -> BakeOptions:
        return BakeOptions(
            model=self.model, target=self.target, name=self.name, normal_source=self.normal_source,
            weighting=self.weighting, color_type=self.color_type, preview_material=self.preview_material,
            resolution=self.resolution, width=self.width, height=self.height, margin=self.margin,
            uv_map=self.uv_map, float_image=self.float_image, filepath=self.filepath,
            file_depth="" if self.file_depth == "DEFAULT" else self.file_depth, shared=self.shared,
        )

    def invoke(self, context, event):
        """Image bakes from the UI run modally: progress in the status bar, Esc cancels."""
        if self.target != "IMAGE" or bpy.app.background or context.window is None:
            return self.execute(context)
        prepared = self.prepare(context)
        if prepared is None:
            return {"CANCELLED"}
        options, meshes = prepared
        self._was_edit = context.mode == "EDIT_MESH"
        if self._was_edit:
            bpy.ops.object.mode_set(mode="OBJECT")
        depsgraph = context.evaluated_depsgraph_get()
        lighting = read_lighting(context.scene, context.view_layer, depsgraph)
        for message in lighting.warnings:
            self.report({"WARNING"}, message)
        self._options = options
        self._steps = iter_bake_images(meshes, depsgraph, lighting, options, save=save_image)
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(0.02, window=context.window)
        window_manager.progress_begin(0, 100)
        window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()  # nothing is written before an image's texels are all shaded
            self._end_modal(context)
            self.report({"WARNING"}, "Image bake cancelled: the images were left as they were")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        deadline = time.perf_counter() + 0.1  # work in slices so the UI stays responsive
        try:
            while time.perf_counter() < deadline:
                context.window_manager.progress_update(100 * next(self._steps))
        except StopIteration as finished:
            self._end_modal(context)
            return self.report_images(finished.value, self._options)
        except (BakeError, OSError, ValueError) as error:
            self._end_modal(context)
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}

    def _end_modal(self, context) -> None:
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        if self._was_edit:
            bpy.ops.object.mode_set(mode="EDIT")

    def prepare(self, context):
        """The options and the selected meshes, or None (reported) when the options are wrong."""
        try:
            options = self.bake_options()
        except BakeError as error:
            self.report({"ERROR"}, str(error))
            return None
        meshes, others = mesh_objects(selected_objects(context))
        if others:
            self.report({"WARNING"}, f"Skipped objects that are not meshes: {', '.join(others)}")
        return options, meshes

    def execute(self, context):
        prepared = self.prepare(context)
        if prepared is None:
            return {"CANCELLED"}
        options, meshes = prepared
        with object_mode(context):
            depsgraph = context.evaluated_depsgraph_get()
            lighting = read_lighting(context.scene, context.view_layer, depsgraph)
            for message in lighting.warnings:
                self.report({"WARNING"}, message)
            if options.target == "IMAGE":
                return self.bake_images(context, meshes, depsgraph, lighting, options)
            return self.bake_vertex_colors(context, meshes, depsgraph, lighting, options)

    def bake_vertex_colors(self, context, meshes, depsgraph, lighting, options):
        baked, failed = [], []
        progress = Progress(context, len(meshes), "baking")
        try:
            for index, obj in enumerate(meshes):
                progress.step(index, obj.name)
                try:
                    baked.append(bake_object(obj, depsgraph, lighting, options))
                except BakeError as error:
                    failed.append(str(error))
                except Exception as error:  # keep Blender running; say what failed
                    traceback.print_exc()
                    failed.append(f"'{obj.name}' failed: {type(error).__name__}: {error}")
        finally:
            progress.end()
        for message in failed:
            self.report({"ERROR"}, message)
        if not baked:
            return {"CANCELLED"}
        self.report({"INFO"}, self.vertex_summary(baked))
        return {"FINISHED"}

    def vertex_summary(self, baked) -> str:
        values = sum(r.samples for r in baked)
        seconds = sum(r.seconds for r in baked)
        domains = "/".join(sorted({r.domain.lower() for r in baked}))
        text = (
            f"Baked {DEFAULT_NAMES[self.model]} into '{baked[0].attribute}' on {plural(len(baked), 'object')} "
            f"({plural(values, domains + ' value')}, {seconds:.2f} s)"
        )
        if self.model in ("PHONG", "FAST_PHONG"):
            text += (
                f". {DEFAULT_NAMES[self.model]} on vertex colours equals Gouraud (it is evaluated at the vertices); "
                "bake to an image for per-pixel shading"
            )
        return text

    def bake_images(self, context, meshes, depsgraph, lighting, options):
        progress = Progress(context, 100, "baking images,")
        try:
            results = bake_images(
                meshes, depsgraph, lighting, options, progress=lambda f: progress.fraction(f), save=save_image
            )
        except (BakeError, OSError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        except Exception as error:  # keep Blender running; say what failed
            traceback.print_exc()
            self.report({"ERROR"}, f"Image bake failed: {type(error).__name__}: {error}")
            return {"CANCELLED"}
        finally:
            progress.end()
        return self.report_images(results, options)

    def report_images(self, results, options) -> set[str]:
        for result in results:
            if result.degenerate:
                self.report(
                    {"WARNING"},
                    f"'{result.image}': skipped {plural(result.degenerate, 'triangle')} with no area in the UV map",
                )
        seconds = sum(r.seconds for r in results)
        first = results[0]
        saved = [r.filepath for r in results if r.filepath]
        self.report(
            {"INFO"},
            f"Baked {DEFAULT_NAMES[self.model]} into {plural(len(results), 'image')} ('{first.image}'"
            f"{', …' if len(results) > 1 else ''}) at {first.width}×{first.height}: "
            f"{plural(sum(r.covered for r in results), 'texel')} covered, margin {options.margin} px, {seconds:.2f} s"
            + (f"; saved {', '.join(saved)}" if saved else ""),
        )
        return {"FINISHED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for name in ("model", "target", "name", "normal_source", "weighting"):
            layout.prop(self, name)
        if self.target == "VERTEX_COLORS":
            layout.prop(self, "color_type")
            layout.prop(self, "preview_material")
            return
        for name in (
            "resolution", "width", "height", "margin", "uv_map", "float_image", "shared", "filepath", "file_depth",
            "preview_material",
        ):
            layout.prop(self, name)
