"""The bake pipeline for colour attributes:

    mesh & scene (bpy) → arrays → samples (vertices | face centroids) → model → illumination
    → writer (colour attribute)

Operators call :func:`bake_object` and :func:`recompute_object_normals`; both raise
:class:`BakeError` with a message for the user and write nothing when they do.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

from .blender import scene as read
from .blender import write
from .blender.lights import SceneLighting
from .errors import BakeError
from .shading.models import MODELS, face_samples, shade, vertex_samples
from .shading.normals import WEIGHTINGS, face_normals, vertex_normals

TARGETS = ("VERTEX_COLORS", "IMAGE")
NORMAL_SOURCES = ("FACE_AVERAGE", "MESH")
DEFAULT_NAMES = {"FLAT": "Flat", "GOURAUD": "Gouraud", "PHONG": "Phong", "FAST_PHONG": "Fast Phong"}


@dataclass(frozen=True)
class BakeOptions:
    model: str = "GOURAUD"
    target: str = "VERTEX_COLORS"
    name: str = ""
    normal_source: str = "FACE_AVERAGE"
    weighting: str = "UNIFORM"
    color_type: str = "FLOAT_COLOR"
    preview_material: bool = False
    # Image target only.
    resolution: int = 1024
    width: int = 0  # 0: the resolution
    height: int = 0
    margin: int = 16
    uv_map: str = ""  # empty: the active render UV map
    float_image: bool = True
    filepath: str = ""
    file_depth: str = ""  # empty: the format's default (EXR half, PNG/TIFF 8-bit)
    shared: bool = False

    def __post_init__(self) -> None:
        for value, allowed in (
            (self.model, MODELS),
            (self.target, TARGETS),
            (self.normal_source, NORMAL_SOURCES),
            (self.weighting, WEIGHTINGS),
            (self.color_type, write.COLOR_TYPES),
        ):
            if value not in allowed:
                raise BakeError(f"'{value}' is not one of {', '.join(allowed)}")

    @property
    def attribute_name(self) -> str:
        return self.name or DEFAULT_NAMES[self.model]


class Stopwatch:
    """Seconds per pipeline stage, so ``make bench`` reports where a bake's time goes."""

    def __init__(self) -> None:
        self.stages: dict[str, float] = {}
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.stages[stage] = self.stages.get(stage, 0.0) + now - self._last
        self._last = now

    @property
    def total(self) -> float:
        return sum(self.stages.values())


@dataclass(frozen=True)
class BakeResult:
    object_name: str
    attribute: str
    domain: str
    samples: int
    stages: dict[str, float]

    @property
    def seconds(self) -> float:
        return sum(self.stages.values())


def require_viewer(obj, lighting, face_rows) -> None:
    """A specular term needs ``V``: refuse a bake without a camera when a face has ks > 0."""
    if lighting.viewer is None and lighting.needs_viewer(face_rows):
        raise BakeError(
            f"The scene has no camera, and '{obj.name}' has a material with a specular term (ks > 0): "
            "add a camera to view it from, or set ks to 0"
        )


def bake_object(obj, depsgraph, scene_lighting: SceneLighting, options: BakeOptions) -> BakeResult:
    """Bake one mesh object's illumination into a colour attribute of its mesh.

    (Image textures: :func:`bake_image.bake_images`.)
    """
    clock = Stopwatch()
    mesh = obj.data
    if read.is_linked(obj):
        raise BakeError(f"'{obj.name}' is linked from a library and cannot be written to; make it local first")
    write.check_attribute_name(mesh, options.attribute_name)
    evaluated = read.evaluated_mesh(obj, depsgraph)
    if not read.same_topology(obj, evaluated):
        raise BakeError(
            f"A modifier of '{obj.name}' changes its topology, so its vertex colours cannot hold the "
            "bake: apply it or bake to an image"
        )
    clock.lap("checks")
    arrays = read.read_object(obj, evaluated, corner_normals=options.normal_source == "MESH")
    lighting = dataclasses.replace(scene_lighting.lighting, materials=arrays.materials)
    geometry = arrays.mesh
    require_viewer(obj, lighting, geometry.face_material)
    clock.lap("read arrays")
    if options.model == "FLAT":
        faces = face_normals(geometry)
        clock.lap("face normals")
        colors = geometry.corner_values(shade(face_samples(geometry, faces), lighting))
        domain = "CORNER"
    else:
        normals = None
        if options.normal_source == "FACE_AVERAGE":
            faces = face_normals(geometry)
            clock.lap("face normals")
            normals, _ = vertex_normals(geometry, options.weighting, faces, fallback=arrays.fallback_normals)
            clock.lap("vertex normals")
        samples = vertex_samples(geometry, normals)
        colors, domain = shade(samples.samples, lighting), samples.domain
    clock.lap("shading")
    attribute = write.write_color_attribute(mesh, options.attribute_name, domain, colors, options.color_type)
    if options.preview_material:
        write.show_preview(obj, write.preview_material())
    clock.lap("write")
    return BakeResult(obj.name, attribute.name, domain, len(colors), clock.stages)


def recompute_object_normals(obj, weighting: str) -> int:
    """Face-averaged vertex normals written as the mesh's custom normals; returns the count.

    Computed in world space (spec) from the original mesh (custom normals belong to the
    original vertices, whatever the modifiers do), then taken back to object space.
    """
    if read.is_linked(obj):
        raise BakeError(f"'{obj.name}' is linked from a library and cannot be written to; make it local first")
    if weighting not in WEIGHTINGS:
        raise BakeError(f"'{weighting}' is not one of {', '.join(WEIGHTINGS)}")
    mesh = obj.data
    arrays = read.read_object(obj, mesh)
    normals, _ = vertex_normals(arrays.mesh, weighting, fallback=arrays.fallback_normals)
    local = read.normals_to_object(normals, arrays.matrix)
    if len(local):
        write.set_custom_normals(mesh, local)
    return len(local)


def mesh_objects(objects) -> tuple[list, list]:
    """Split a selection into mesh objects and the names of the others."""
    meshes = [o for o in objects if o.type == "MESH"]
    others = [o.name for o in objects if o.type != "MESH"]
    return meshes, others

