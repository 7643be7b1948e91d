"""The add-on's operators: thin wrappers that validate, call the pipeline and report."""

import bpy

from .bake import SHADING_MODELS_OT_bake
from .export import SHADING_MODELS_OT_export_image
from .live import SHADING_MODELS_OT_live
from .material import SHADING_MODELS_OT_diffuse_from_base, SHADING_MODELS_OT_specular_from_principled
from .normals import SHADING_MODELS_OT_recompute_normals
from .preview import SHADING_MODELS_OT_preview
from .remove_preview import SHADING_MODELS_OT_remove_preview

CLASSES = (
    SHADING_MODELS_OT_bake,
    SHADING_MODELS_OT_recompute_normals,
    SHADING_MODELS_OT_diffuse_from_base,
    SHADING_MODELS_OT_specular_from_principled,
    SHADING_MODELS_OT_preview,
    SHADING_MODELS_OT_export_image,
    SHADING_MODELS_OT_remove_preview,
    SHADING_MODELS_OT_live,
)


register, unregister = bpy.utils.register_classes_factory(CLASSES)
