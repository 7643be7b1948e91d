"""Material operators: ``Od`` from the base colour, and ``ks``, ``n``, ``Os`` from the Principled BSDF."""

from __future__ import annotations

import bpy

from ..addon.blender.library import MAKE_MATERIALS_LOCAL, library_problem
from ..addon.blender.scene import bake_material
from ..addon.blender.textures import node_label, principled_bsdf
from ..addon.shading.materials import principled_specular


def context_material(context):
    """The material of the Properties editor, else the active object's active material;
    where that is the bake's preview, the material the bake reads through it (None: the
    slot had none)."""
    obj = getattr(context, "object", None)
    material = getattr(context, "material", None)
    if material is None and obj is not None:
        material = obj.active_material
    return bake_material(obj, material)


def base_color(material) -> tuple[float, float, float]:
    """The Principled BSDF's Base Color when the material has one, else its viewport colour."""
    bsdf, _ = principled_bsdf(material)
    if bsdf is not None:
        return tuple(bsdf.inputs["Base Color"].default_value[:3])
    return tuple(material.diffuse_color[:3])


def poll_material(cls, context) -> bool:
    """Shared ``poll``: an editable material in the context."""
    material = context_material(context)
    if material is None:
        obj = getattr(context, "object", None)
        preview = obj is not None and obj.active_material is not None
        cls.poll_message_set("The slot shows the bake's preview over no material: bakes use the default coefficients"
                             if preview else "No active material")
        return False
    problem = library_problem(material, f"The material '{material.name}'", f"make it local first ({MAKE_MATERIALS_LOCAL})")
    if problem:
        cls.poll_message_set(problem)
        return False
    return True


class SHADING_MODELS_OT_diffuse_from_base(bpy.types.Operator):
    """Set the diffuse colour Od from the material's base colour (Principled BSDF, else viewport colour)"""

    bl_idname = "shading_models.diffuse_from_base"
    bl_label = "From Base Colour"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return poll_material(cls, context)

    def execute(self, context):
        material = context_material(context)
        color = base_color(material)
        material.shading_models.diffuse_color = color
        bsdf, _ = principled_bsdf(material)
        if bsdf is not None and bsdf.inputs["Base Color"].is_linked:  # said, as From Principled BSDF says its inputs
            source = bsdf.inputs["Base Color"].links[0].from_node
            self.report({"WARNING"}, (
                f"The Base Color of {node_label(bsdf)} is linked to {node_label(source)}: its unlinked value was used, "
                "not what the link gives; the Diffuse Source Base Color reads that (a texture) at every sample"
            ))
        self.report({"INFO"}, f"Diffuse colour of '{material.name}' set to ({color[0]:.3f}, {color[1]:.3f}, {color[2]:.3f})")
        return {"FINISHED"}


PRINCIPLED_INPUTS = ("Roughness", "IOR", "Specular IOR Level", "Specular Tint", "Metallic", "Base Color")


class SHADING_MODELS_OT_specular_from_principled(bpy.types.Operator):
    """Set ks, n and Os from the material's Principled BSDF: n from Roughness (Blinn-Phong/Beckmann), ks and Os \
from its reflectance at normal incidence (IOR, Specular IOR Level and Tint, Metallic)"""

    bl_idname = "shading_models.specular_from_principled"
    bl_label = "From Principled BSDF"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not poll_material(cls, context):
            return False
        bsdf, why = principled_bsdf(context_material(context))
        if bsdf is None:
            cls.poll_message_set(f"The material has no Principled BSDF to read: {why}")
            return False
        return True

    def execute(self, context):
        material = context_material(context)
        bsdf, _ = principled_bsdf(material)
        values = {name: bsdf.inputs[name].default_value for name in PRINCIPLED_INPUTS}
        settings = material.shading_models
        mapped = principled_specular(
            values["Roughness"], values["IOR"], values["Specular IOR Level"], tuple(values["Specular Tint"])[:3],
            values["Metallic"], tuple(values["Base Color"])[:3], settings.specular_model,
        )
        settings.ks, settings.shininess, settings.specular_color = mapped.ks, mapped.shininess, mapped.specular_color
        linked = [name for name in PRINCIPLED_INPUTS[:-1] if bsdf.inputs[name].is_linked]
        if linked:
            self.report({"WARNING"}, f"{', '.join(linked)} of {node_label(bsdf)} {'is' if len(linked) == 1 else 'are'} "
                        "linked: the unlinked value was used")
        r, g, b = mapped.specular_color
        self.report({"INFO"}, f"'{material.name}' from {node_label(bsdf)}: ks {mapped.ks:.3f}, n {mapped.shininess:.1f} "
                    f"({settings.specular_model}), Os ({r:.3f}, {g:.3f}, {b:.3f})")
        return {"FINISHED"}
