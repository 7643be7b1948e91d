"""The add-on's settings on Blender's data: materials, lights and the scene.

Names are part of the public interface (batch scripts use them):
``Material.shading_models.{ka, kd, ks, shininess, diffuse_source, diffuse_color, specular_color,
specular_model, albedo_resolution}``,
``Light.shading_models.intensity`` and
``Scene.shading_models.{ambient_color, ambient_intensity, attenuation}`` plus the sidebar's
bake settings. Defaults are those of docs/theory.md.
"""

from __future__ import annotations

from dataclasses import MISSING, fields

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from . import live
from .shading.equation import TERMS
from .shading.materials import Material
from .shading.models import MODELS
from .shading.specular import SPECULAR_MODELS
from .surface import BakeOptions
from .targets import BAKE_TARGETS
from .targets.attribute import AttributeOptions
from .targets.image import ImageOptions
from .targets.sheet import EXTRAS

DEFAULT = Material()


def option_default(options: type, name: str):
    """The default of the option field ``name`` of the dataclass ``options``: the one place a
    bake option's default is written, which its properties take."""
    for f in fields(options):
        if f.name == name:
            if f.default is MISSING:
                raise ValueError(f"{options.__name__}.{name} has no default")
            return f.default
    raise ValueError(f"{options.__name__} has no option {name!r}")


def _default(name: str):
    return option_default(BakeOptions, name)

# Enum items derived from the registries: a new model, target, extra or specular model
# appears here by being registered there.
MODEL_ITEMS = [(m.id, m.label, m.description) for m in MODELS.values()]
MODEL_IDS = tuple(MODELS)
TARGET_ITEMS = [(t.id, t.label, t.description) for t in BAKE_TARGETS.values()]
EXTRA_ITEMS = [(key, e.label, e.description) for key, e in EXTRAS.items()]
SPECULAR_MODEL_ITEMS = [(m.id, m.label, m.description) for m in SPECULAR_MODELS]
NORMAL_SOURCE_ITEMS = [
    ("FACE_AVERAGE", "Face Average", "Vertex normals averaged from the faces around each vertex"),
    ("MESH", "Mesh", "The mesh's own normals: sharp edges and custom normals included"),
]
WEIGHTING_ITEMS = [
    ("UNIFORM", "Uniform", "Every face counts the same (the lecture notes' formula)"),
    ("AREA", "Area", "Faces count by their area"),
    ("ANGLE", "Angle", "Faces count by their corner angle at the vertex (what Blender uses)"),
]
SAMPLES_ITEMS = [
    ("1", "1", "One sample at each pixel centre: exact pixel-centre values, aliased edges"),
    ("4", "4", "A rotated 2 × 2 grid: 5 levels along near-vertical and near-horizontal edges, 4× the time"),
    ("9", "9", "A rotated 3 × 3 grid: 10 levels along edges, 9× the time"),
    ("16", "16", "A rotated 4 × 4 grid: 17 levels along edges, 16× the time"),
]
FRAMING_ITEMS = [
    ("CAMERA", "Camera", "Exactly the camera's view, as a render shows it"),
    ("FIT", "Fit Selected", "The camera's view cropped to the selected objects and scaled up, so small objects fill the tile"),
]
DIFFUSE_SOURCE_ITEMS = [
    ("BASE_COLOR", "Base Color",
     "The Base Color of the material's Principled BSDF: its value, or the Image Texture driving it, sampled at "
     "each sample's UV as Cycles samples it (the viewport colour for a material without nodes)"),
    ("CUSTOM", "Custom", "The Diffuse Colour set here"),
    ("CYCLES_ALBEDO", "Cycles Albedo",
     "Any node tree: Cycles bakes the material's albedo (its Diffuse Color pass, specular layer taken out) into a "
     "temporary image through the active render UV map, and Od is read from it"),
]
TERM_ITEMS = [(t.id, t.label, t.description) for t in TERMS]
PACK_ITEMS = [("NONE", "Empty", "0 in this channel"), *TERM_ITEMS]
COLOR_TYPE_ITEMS = [
    ("FLOAT_COLOR", "Float", "32-bit float per channel, linear and unclamped"),
    ("BYTE_COLOR", "Byte", "8-bit per channel, clamped to 0–1 and stored sRGB-encoded"),
]


# The bake settings exist on the scene (the sidebar's choices) and on the operators that
# take them: one definition each, so names, items and defaults cannot drift apart.


def model_property():
    return EnumProperty(name="Model", description="Shading model to bake", items=MODEL_ITEMS, default=_default("model"))


def target_property():
    return EnumProperty(name="Target", description="Where the bake is stored", items=TARGET_ITEMS, default="VERTEX_COLORS")


def normal_source_property(description: str = "Which vertex normals the bake uses"):
    return EnumProperty(
        name="Normals", description=description, items=NORMAL_SOURCE_ITEMS, default=_default("normal_source"),
    )


def weighting_property(description: str = "How faces are weighted when averaging normals"):
    return EnumProperty(name="Weighting", description=description, items=WEIGHTING_ITEMS, default=_default("weighting"))


def threads_property():
    return IntProperty(
        name="Threads", description="Threads for the bake's hot passes; 0 uses every core (the result is the same)",
        default=_default("threads"), min=0, soft_max=64,
    )


def terms_property():
    return EnumProperty(
        name="Terms",
        description=(
            "The terms of the illumination equation the bake holds, added up (Ambient, Diffuse and Specular: the full "
            "illumination; only the diffuse and ambient terms need no camera). Occlusion is ambient occlusion's A "
            "itself, baked on its own, split or packed into a channel"
        ),
        items=TERM_ITEMS, options={"ENUM_FLAG"}, default=set(_default("terms")),
    )


def split_terms_property():
    return BoolProperty(
        name="Split Terms",
        description=(
            "One output per chosen term ('<name> Diffuse', …; files get '_diffuse', …) instead of their sum, from one "
            "shading pass: they add up to the sum within float rounding"
        ),
        default=_default("split_terms"),
    )


def shadows_property():
    return BoolProperty(
        name="Shadows",
        description=(
            "Each light's share is 0 where the way to it is blocked (FvDFH eq. 16.24's shadow factor): by the meshes "
            "Cycles renders with their Shadow ray visibility on, its light linking's blockers, unless the light's Cast "
            "Shadow is off. Hard shadows: a light's radius, a sun's angle are ignored"
        ),
        default=_default("shadows"),
    )


def ambient_occlusion_property():
    return BoolProperty(
        name="Ambient Occlusion",
        description=(
            "Multiply the ambient term by A, the unoccluded share of the hemisphere about the normal (cosine-weighted, "
            "within AO Distance): corners and creases get less ambient light. The Occlusion term bakes A itself"
        ),
        default=_default("ambient_occlusion"),
    )


def ao_samples_property():
    return IntProperty(
        name="AO Samples",
        description=(
            "Rays of ambient occlusion about each normal: a fixed set of twice as many directions over the sphere, "
            "the same for every point (the same bake twice is the same); more is smoother and slower"
        ),
        # Soft limits only: a value out of range is the options' error ("must be between 1 and 1024"), where a
        # hard limit would clamp it without a word (a script's 2000 baked with 1024 rays).
        default=_default("ao_samples"), soft_min=1, soft_max=256,
    )


def ao_distance_property():
    return FloatProperty(
        name="AO Distance",
        description="How far an occluder can be along a ray of ambient occlusion and still occlude (scene units)",
        default=_default("ao_distance"), soft_min=0.01, soft_max=10.0, subtype="DISTANCE", unit="LENGTH",
    )


def light_only_property():
    return BoolProperty(
        name="Light Only",
        description=(
            "The light reaching the surface: the equation with Od = Os = 1, for engines that multiply vertex "
            "colours by their own albedo texture"
        ),
        default=_default("light_only"),
    )


def fast_phong_tolerance_property():
    return FloatProperty(
        name="Fast Phong Tolerance",
        description=(
            "Largest difference from Phong that Fast Phong may make, per channel: triangles whose Taylor error "
            "could exceed it are shaded by exact Phong (1/255 = 0.0039, one step of an 8-bit channel; a large "
            "value shows Bishop & Weimer's method alone)"
        ),
        default=_default("fast_phong_tolerance"), min=0.0, soft_max=0.1, precision=4, step=1,
    )


def respect_sharp_property():
    return BoolProperty(
        name="Respect Sharp",
        description=(
            "Face Average only within each smooth fan: split at sharp edges and flat faces, as Blender's own "
            "normals are (a cube shades as a cube); off averages all faces around a vertex (the notes' formula)"
        ),
        default=_default("respect_sharp"),
    )


def scale_property():
    return FloatProperty(
        name="Scale",
        description="Multiply the values by this before they are stored (0.5 for engines that double vertex colours)",
        default=_default("scale"), min=0.0, soft_max=4.0, step=10,
    )


def file_property(description: str):
    """A file to write: '//' relative to the .blend, as Blender's own path properties."""
    return StringProperty(
        name="File", description=description, default="", subtype="FILE_PATH", options={"PATH_SUPPORTS_BLEND_RELATIVE"},
    )


def color_type_property():
    return EnumProperty(
        name="Colour Type", description="Storage of the colour attribute", items=COLOR_TYPE_ITEMS,
        default=option_default(AttributeOptions, "color_type"),
    )


def pack_property(channel: str):
    return EnumProperty(
        name=f"Pack {channel}",
        description=(
            f"Channel packing: the term whose luminance (Rec. 709 Y of the linear colour) the image's {channel} "
            "channel holds, e.g. R diffuse, G specular, B ambient; Empty in all three: not packed"
        ),
        items=PACK_ITEMS, default=option_default(ImageOptions, f"pack_{channel.lower()}"),
    )


# Live re-bakes when a property a bake reads changes (addon/live.py); Blender sends no
# depsgraph update for the add-on's own properties, so they say it through ``update``.
LIVE = live.property_changed


def live_input(deferred):
    """A shared property definition, with Live's ``update``."""
    return deferred.function(**deferred.keywords, update=LIVE)


class ShadingModelsMaterial(bpy.types.PropertyGroup):
    ka: FloatProperty(
        name="Ambient (ka)", description="Share of the ambient light the surface reflects: ka·Od·Ia",
        default=DEFAULT.ka, min=0.0, max=1.0, subtype="FACTOR", update=LIVE,
    )
    kd: FloatProperty(
        name="Diffuse (kd)", description="Diffuse reflection coefficient: kd·Od·Il·(N·L)",
        default=DEFAULT.kd, min=0.0, max=1.0, subtype="FACTOR", update=LIVE,
    )
    ks: FloatProperty(
        name="Specular (ks)", description="Specular reflection coefficient: ks·Os·Il·(R·V)^n",
        default=DEFAULT.ks, min=0.0, max=1.0, subtype="FACTOR", update=LIVE,
    )
    shininess: FloatProperty(
        name="Shininess (n)", description="Specular exponent n: higher is a smaller, sharper highlight",
        default=DEFAULT.shininess, min=1.0, soft_max=512.0, max=10000.0, update=LIVE,
    )
    diffuse_source: EnumProperty(
        name="Diffuse Source", description="Where the diffuse colour Od comes from",
        items=DIFFUSE_SOURCE_ITEMS, default="BASE_COLOR", update=LIVE,
    )
    albedo_resolution: IntProperty(
        name="Albedo Resolution", description="Size of the temporary image Cycles bakes the albedo into (Cycles Albedo)",
        default=1024, min=16, max=16384, soft_max=4096, update=LIVE,
    )
    diffuse_color: FloatVectorProperty(
        name="Diffuse Colour (Od)", description="Colour of the ambient and diffuse reflection (linear), when the source is Custom",
        default=DEFAULT.diffuse_color, size=3, min=0.0, max=1.0, subtype="COLOR", update=LIVE,
    )
    specular_color: FloatVectorProperty(
        name="Specular Colour (Os)", description="Colour of the specular highlight (linear)",
        default=DEFAULT.specular_color, size=3, min=0.0, max=1.0, subtype="COLOR", update=LIVE,
    )
    specular_model: EnumProperty(
        name="Specular Model", description="How the highlight's cosine is measured",
        items=SPECULAR_MODEL_ITEMS, default=DEFAULT.specular_model, update=LIVE,
    )


class ShadingModelsLight(bpy.types.PropertyGroup):
    intensity: FloatProperty(
        name="Intensity (Il)", description="Textbook intensity of the light, multiplied by its colour (watts play no part)",
        default=1.0, min=0.0, soft_max=10.0, update=LIVE,
    )


class ShadingModelsScene(bpy.types.PropertyGroup):
    ambient_color: FloatVectorProperty(
        name="Ambient Colour", description="Colour of the ambient light Ia (linear)",
        default=(1.0, 1.0, 1.0), size=3, min=0.0, max=1.0, subtype="COLOR", update=LIVE,
    )
    ambient_intensity: FloatProperty(
        name="Ambient Intensity", description="Strength of the ambient light: Ia = colour × intensity",
        default=1.0, min=0.0, soft_max=10.0, update=LIVE,
    )
    attenuation: FloatVectorProperty(
        name="Attenuation", description="c0, c1, c2 of f_att(d) = min(1, 1/(c0 + c1·d + c2·d²)), d in scene units",
        default=(1.0, 0.0, 0.0), size=3, min=0.0, soft_max=10.0, update=LIVE,
    )
    # The sidebar's choices, passed to the operators when its buttons are pressed.
    model: live_input(model_property())
    target: target_property()
    normal_source: live_input(normal_source_property())
    weighting: live_input(weighting_property())
    light_only: live_input(light_only_property())
    scale: live_input(scale_property())
    # Live bakes colour attributes, where FAST_PHONG is GOURAUD: its tolerance changes nothing there.
    fast_phong_tolerance: fast_phong_tolerance_property()
    respect_sharp: live_input(respect_sharp_property())
    color_type: live_input(color_type_property())
    terms: live_input(terms_property())
    split_terms: live_input(split_terms_property())
    shadows: live_input(shadows_property())
    ambient_occlusion: live_input(ambient_occlusion_property())
    ao_samples: live_input(ao_samples_property())
    ao_distance: live_input(ao_distance_property())
    preview_material: BoolProperty(
        name="Preview Material", description="Show the bake in Material Preview and renders through an emission material",
        default=option_default(AttributeOptions, "preview_material"),
    )
    lights_used: StringProperty(
        name="Lights Used", description="The lights the last bake or preview counted (those Cycles bakes with)",
        default="",
    )
    attribute_name: StringProperty(
        name="Name", description="Colour attribute to write; empty uses the model's name",
        default=option_default(AttributeOptions, "name"), update=LIVE,
    )
    live: BoolProperty(
        name="Live",
        description=(
            "Keep the selected meshes' colour attributes baked while you change a coefficient, a light, the "
            "camera or the mesh (the sidebar's model and settings; one re-bake per frame at most, no undo steps). "
            "Never saved: a file opens with it off"
        ),
        get=live.toggle_get, set=live.toggle_set,
    )


CLASSES = (ShadingModelsMaterial, ShadingModelsLight, ShadingModelsScene)
POINTERS = ((bpy.types.Material, ShadingModelsMaterial), (bpy.types.Light, ShadingModelsLight), (bpy.types.Scene, ShadingModelsScene))


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    for owner, group in POINTERS:
        owner.shading_models = PointerProperty(type=group, name="Shading Models", description="Shading Models settings")


def unregister() -> None:
    for owner, _ in reversed(POINTERS):
        del owner.shading_models
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
