"""Panels: material coefficients, light intensity, scene ambient light, and the 3D View sidebar."""

from __future__ import annotations

import bpy

from . import live
from .blender.scene import bake_material
from .blender.textures import diffuse_source
from .settings import option_names, scene_options
from .shading.color import readout
from .shading.specular import SPECULAR_MODELS, specular_index
from .targets import BAKE_TARGETS, preview


class _PropertiesPanel:
    """A panel of the Properties editor, shown when the context has ``owner`` (material, light)."""

    bl_label = "Shading Models"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    owner = ""

    @classmethod
    def poll(cls, context):
        return not cls.owner or getattr(context, cls.owner, None) is not None


def draw_diffuse_source(column, material, settings, obj) -> None:
    """What the diffuse source reads (by node, and through which UV map), or the Custom colour."""
    source = diffuse_source(material, obj.data if obj is not None and obj.type == "MESH" else None)
    if source.kind in ("CUSTOM", "UNREADABLE"):
        if source.kind == "UNREADABLE":
            column.label(text=source.problem, icon="ERROR")
            column.label(text="Od is the Custom colour instead:")
        row = column.row(align=True)
        row.prop(settings, "diffuse_color")
        row.operator("shading_models.diffuse_from_base", text="", icon="EYEDROPPER")
        column.label(text=readout(settings.diffuse_color))
        return
    column.label(text=source.text, icon="TEXTURE" if source.kind in ("TEXTURE", "CYCLES_ALBEDO") else "NODE_MATERIAL")
    if source.kind == "CYCLES_ALBEDO":
        column.prop(settings, "albedo_resolution")
    elif not source.textured:
        column.label(text=readout(source.color))


class SHADING_MODELS_PT_material(_PropertiesPanel, bpy.types.Panel):
    bl_context = owner = "material"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        obj = getattr(context, "object", None)
        material = bake_material(obj, context.material)
        if material is not context.material:  # the bake's preview shows here: edit what bakes read
            if material is None:
                layout.label(text="The bake's preview over an empty slot: bakes use the default coefficients",
                             icon="INFO")
                return
            layout.label(text=f"The bake's preview: bakes read '{material.name}', shown here", icon="INFO")
        settings = material.shading_models
        layout.label(text="I = ka·Od·Ia + Σ Il·(kd·Od·(N·L) + ks·Os·spec)")
        column = layout.column(heading="Ambient")
        column.prop(settings, "ka")
        column = layout.column(heading="Diffuse")
        column.prop(settings, "kd")
        column.prop(settings, "diffuse_source")
        draw_diffuse_source(column, material, settings, obj)
        column = layout.column(heading="Specular")
        column.operator("shading_models.specular_from_principled", icon="NODE_MATERIAL")
        column.prop(settings, "ks")
        column.prop(settings, "shininess")
        column.prop(settings, "specular_color")
        column.prop(settings, "specular_model")
        column.label(text=SPECULAR_MODELS[specular_index(settings.specular_model)].formula)


class SHADING_MODELS_PT_light(_PropertiesPanel, bpy.types.Panel):
    bl_context = "data"
    owner = "light"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        light = context.light
        layout.prop(light.shading_models, "intensity")
        layout.prop(light, "color")
        if light.type == "AREA":
            layout.label(text="An area light is lit as a point light at its centre", icon="INFO")


class SHADING_MODELS_PT_scene(_PropertiesPanel, bpy.types.Panel):
    bl_context = "scene"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.scene.shading_models
        column = layout.column(heading="Ambient Light")
        column.prop(settings, "ambient_color")
        column.prop(settings, "ambient_intensity")
        column = layout.column(heading="Attenuation")
        column.prop(settings, "attenuation")
        column.label(text="f_att(d) = min(1, 1/(c0 + c1·d + c2·d²))")


def draw_live(layout, scene) -> None:
    """The Live toggle, what it keeps baked, or why it turned itself off."""
    layout.prop(scene.shading_models, "live", toggle=True, icon="REC" if live.is_on(scene) else "PLAY")
    session = live.session()
    if live.is_on(scene):
        layout.label(text=f"Live: {', '.join(session.objects)}", icon="INFO")
    elif live.message():
        layout.label(text=live.message(), icon="ERROR")


def draw_rays(layout, settings) -> None:
    """Shadows and ambient occlusion, and AO's samples and distance where they count (A
    multiplies the ambient term, or the Occlusion term bakes it)."""
    column = layout.column(heading="Rays")
    column.prop(settings, "shadows")
    column.prop(settings, "ambient_occlusion")
    sub = column.column()
    sub.active = settings.ambient_occlusion or "OCCLUSION" in settings.terms
    sub.prop(settings, "ao_samples")
    sub.prop(settings, "ao_distance")


class SHADING_MODELS_PT_sidebar(bpy.types.Panel):
    bl_label = "Shading Models"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Shading"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.shading_models
        layout.prop(settings, "model")
        layout.prop(settings, "target")
        layout.prop(settings, "attribute_name")
        layout.prop(settings, "color_type")
        layout.prop(settings, "light_only")
        layout.prop(settings, "terms")
        layout.prop(settings, "split_terms")
        layout.prop(settings, "scale")
        draw_rays(layout, settings)
        if settings.model == "FAST_PHONG":
            layout.prop(settings, "fast_phong_tolerance", text="Tolerance")
        layout.prop(settings, "preview_material")
        column = layout.column(heading="Normals")
        column.prop(settings, "normal_source")
        column.prop(settings, "weighting")
        row = column.row()
        row.active = settings.normal_source == "FACE_AVERAGE"  # the mesh's own normals split already
        row.prop(settings, "respect_sharp")
        operator = layout.operator("shading_models.recompute_normals", icon="NORMALS_VERTEX")
        operator.weighting = settings.weighting
        operator = layout.operator("shading_models.bake", icon="RENDER_STILL")
        operator.target = settings.target
        for name, value in scene_options(settings, option_names(*(t.options for t in BAKE_TARGETS.values()))).items():
            setattr(operator, name, value)
        if settings.target != "IMAGE":  # packing is the image's: a colour bake refuses it (as the CLI does)
            operator.pack_r = operator.pack_g = operator.pack_b = "NONE"
        layout.operator("shading_models.remove_preview", icon="MATERIAL")
        if settings.lights_used:
            layout.label(text=f"Lit by: {settings.lights_used}", icon="LIGHT")
        draw_live(layout, context.scene)
        layout.separator()
        operator = layout.operator("shading_models.preview", icon="IMAGE_DATA")
        for name, value in scene_options(settings, option_names(preview.TARGET.options)).items():
            setattr(operator, name, value)
        sheet = bpy.data.images.get("Shading Models Preview")
        if sheet is not None and sheet.preview is not None:
            layout.template_icon(icon_value=sheet.preview.icon_id, scale=8.0)


CLASSES = (SHADING_MODELS_PT_material, SHADING_MODELS_PT_light, SHADING_MODELS_PT_scene, SHADING_MODELS_PT_sidebar)


register, unregister = bpy.utils.register_classes_factory(CLASSES)
