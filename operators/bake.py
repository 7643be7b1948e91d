"""``shading_models.bake``: bake a shading model's illumination into the selected meshes."""

from __future__ import annotations

import time
from dataclasses import fields

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..addon import properties
from ..addon.errors import BakeError
from ..addon.properties import option_default
from ..addon.surface import MAX_AO_SAMPLES
from ..addon.targets import BAKE_TARGETS
from ..addon.targets.attribute import AttributeOptions
from ..addon.targets.image import MAX_SIZE, ImageOptions
from .common import make_options, poll_selected_meshes, report, run_target, selected_meshes, start

FILE_DEPTH_ITEMS = [
    ("DEFAULT", "Default", "EXR half float; PNG and TIFF 8-bit"),
    ("HALF", "Half", "EXR: 16-bit float"),
    ("FLOAT", "Float", "EXR or TIFF: 32-bit float"),
    ("8", "8-bit", "PNG or TIFF: 8 bits per channel, sRGB-encoded"),
    ("16", "16-bit", "PNG or TIFF: 16 bits per channel, sRGB-encoded"),
]
FLT_MAX = 3.4028234663852886e38  # RNA's "no limit" for a float property
# Targets whose bakes take long enough to run modally from the UI (progress bar, Esc).
MODAL_TARGETS = {"IMAGE"}


class SHADING_MODELS_OT_bake(bpy.types.Operator):
    """Bake the add-on's own illumination (flat, Gouraud, Phong, fast Phong) into the selected meshes"""

    bl_idname = "shading_models.bake"
    bl_label = "Bake Shading"
    bl_options = {"REGISTER", "UNDO"}
    # What the options' own checks accept, for the properties given no hard limit there (a
    # hard limit clamps a script's value without a word: 65536 baked 16384 wide): the
    # command line's ranges (cli.commands.Command.properties).
    checked_ranges = {
        "resolution": (64, MAX_SIZE), "width": (0, MAX_SIZE), "height": (0, MAX_SIZE),
        "ao_samples": (1, MAX_AO_SAMPLES), "ao_distance": (1e-6, FLT_MAX),
    }

    model: properties.model_property()
    target: properties.target_property()
    name: StringProperty(
        name="Name", description=(
            "Colour attribute or image to write; empty uses the model's name ('Gouraud'), for images "
            "'<Model>_<object>' ('Phong_Spot')"
        ), default=option_default(ImageOptions, "name"),
    )
    normal_source: properties.normal_source_property()
    weighting: properties.weighting_property()
    respect_sharp: properties.respect_sharp_property()
    light_only: properties.light_only_property()
    threads: properties.threads_property()
    fast_phong_tolerance: properties.fast_phong_tolerance_property()
    scale: properties.scale_property()
    color_type: properties.color_type_property()
    terms: properties.terms_property()
    split_terms: properties.split_terms_property()
    shadows: properties.shadows_property()
    ambient_occlusion: properties.ambient_occlusion_property()
    ao_samples: properties.ao_samples_property()
    ao_distance: properties.ao_distance_property()
    preview_material: BoolProperty(
        name="Preview Material",
        description=(
            "Show the bake in Material Preview and renders: the object's material slots are linked to an "
            "emission material reading the colour attribute or image (the mesh keeps its own materials; with "
            "split terms, the first)"
        ),
        default=option_default(AttributeOptions, "preview_material"),
    )
    resolution: IntProperty(
        name="Resolution", description="Width and height of the image", default=option_default(ImageOptions, "resolution"),
        min=0, soft_min=64, soft_max=8192, subtype="PIXEL",  # no hard maximum: out of range is an error, not clamped
    )
    width: IntProperty(
        name="Width", description="Image width; 0 uses the resolution", default=option_default(ImageOptions, "width"),
        min=0, soft_max=16384, subtype="PIXEL",
    )
    height: IntProperty(
        name="Height", description="Image height; 0 uses the resolution", default=option_default(ImageOptions, "height"),
        min=0, soft_max=16384, subtype="PIXEL",
    )
    margin: IntProperty(
        name="Margin", description="Texels by which colours extend past the UV islands, so seams survive filtering",
        default=option_default(ImageOptions, "margin"), min=0, soft_max=64, max=1024, subtype="PIXEL",
    )
    uv_map: StringProperty(
        name="UV Map", description="UV map to bake through; empty uses the active render UV map",
        default=option_default(ImageOptions, "uv_map"),
    )
    float_image: BoolProperty(
        name="Float Image", description="32-bit float linear image (off: 8-bit sRGB-encoded)",
        default=option_default(ImageOptions, "float_image"),
    )
    filepath: properties.file_property(
        "Also save the image here (.exr, .png, .tif; '//' is relative to the .blend; {object} and {model} are "
        "filled in); an existing file is replaced"
    )
    file_depth: EnumProperty(
        name="File Depth", description="Bit depth of the saved file", items=FILE_DEPTH_ITEMS,
        default=option_default(ImageOptions, "file_depth"),
    )
    shared: BoolProperty(
        name="Shared Image", description="Bake all selected objects into one image (they must share one UV layout)",
        default=option_default(ImageOptions, "shared"),
    )
    udim: BoolProperty(
        name="UDIM",
        description=(
            "Bake each UV tile the UVs reach (1001, 1002, …) into its tile of a tiled image, one file per tile "
            "(the path gets <UDIM>); an existing tiled image is always baked this way"
        ),
        default=option_default(ImageOptions, "udim"),
    )
    pack_r: properties.pack_property("R")
    pack_g: properties.pack_property("G")
    pack_b: properties.pack_property("B")

    @classmethod
    def poll(cls, context):
        return poll_selected_meshes(cls, context)

    def invoke(self, context, event):
        """Long bakes from the UI run modally: progress in the status bar, Esc cancels."""
        if self.target not in MODAL_TARGETS or bpy.app.background or context.window is None:
            return self.execute(context)
        target = BAKE_TARGETS[self.target]
        options = make_options(self, target)
        if options is None:
            return {"CANCELLED"}
        meshes = selected_meshes(self, context)
        self._was_edit = context.mode == "EDIT_MESH"
        if self._was_edit:
            bpy.ops.object.mode_set(mode="OBJECT")
        try:
            self._steps = target.steps(start(self, context, meshes), options)
        except BakeError as error:
            self._restore_mode()
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self._options = options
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
            return report(self, BAKE_TARGETS[self.target], finished.value, self._options)
        except Exception as error:  # whatever fails, the timer, progress and mode are restored
            self._end_modal(context)
            self.report({"ERROR"}, str(error) if isinstance(error, BakeError) else f"Bake failed: {type(error).__name__}: {error}")
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}

    def _end_modal(self, context) -> None:
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        self._restore_mode()

    def _restore_mode(self) -> None:
        if self._was_edit:
            bpy.ops.object.mode_set(mode="EDIT")

    def execute(self, context):
        target = BAKE_TARGETS[self.target]
        packed = [channel.upper() for channel in "rgb" if getattr(self, f"pack_{channel}") != "NONE"]
        if packed and target is not BAKE_TARGETS["IMAGE"]:  # as the CLI: an option the target does not read is an error
            self.report({"ERROR"}, (
                f"Pack {' and '.join([', '.join(packed[:-1]), packed[-1]] if len(packed) > 1 else packed)} "
                f"appl{'ies' if len(packed) == 1 else 'y'} to image bakes (Target: Image Texture): a colour "
                "attribute holds one colour per pass; use Split Terms for an attribute per term"
            ))
            return {"CANCELLED"}
        options = make_options(self, target)
        if options is None:
            return {"CANCELLED"}
        return run_target(self, context, target, options)

    def draw(self, context):
        """The model and target, then the settings the chosen target takes (its options' fields)."""
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "model")
        layout.prop(self, "target")
        for field in fields(BAKE_TARGETS[self.target].options):
            if field.name != "model":
                layout.prop(self, field.name)
