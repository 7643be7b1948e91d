"""The layer every target stands on: options, the scene's inputs, one object's surface.

    mesh & scene (bpy) → arrays → Surface → [target: samples → model → illumination → writer]

:func:`gather` reads what the whole bake shares once (the objects, the depsgraph, the
lighting); :func:`prepare_surface` turns one object into the numpy core's
:class:`~.shading.models.Surface` (world-space arrays, normals, materials, triangles)
after the checks every target makes. The targets (``targets/``) are siblings on top.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .blender import images, textures
from .blender import scene as read
from .blender.casters import SceneCasters, radius_note, read_casters
from .blender.library import unwritable
from .blender.lights import LightLinks, LightShadow, SceneLighting, read_lighting, specular_viewer_error
from .errors import BakeError
from .shading.color import luminance
from .shading.equation import EQUATION_TERMS, TERM_IDS, Outputs, needs_viewer
from .shading.equation import term as term_entry
from .shading.lighting import Lighting
from .shading.models import MODELS, Surface
from .shading.normals import (
    WEIGHTINGS,
    face_normals,
    fan_normals,
    has_zero_area_face,
    smooth_fans,
    vertex_normals,
)
from .shading.taylor_error import FAST_PHONG_TOLERANCE
from .shading.visibility import CastFactors, Occlusion

NORMAL_SOURCES = ("FACE_AVERAGE", "MESH")
MAX_AO_SAMPLES = 1024


def _check_choice(value: str, allowed, what: str) -> None:
    if value not in allowed:
        raise BakeError(f"'{value}' is not a {what}: one of {', '.join(allowed)}")


@dataclass(frozen=True)
class Output:
    """One thing a bake writes for each object (an attribute, an image) from its one shading
    pass: ``label`` joins the bake's name ("" for the bake itself, "Diffuse" for a split
    term); it holds the colour of the pass's group ``group``, or, packed, in each of R, G, B
    the luminance of a group (``channels``; None: 0)."""

    label: str = ""
    group: int | None = 0
    channels: tuple[int | None, int | None, int | None] | None = None

    def name(self, base: str) -> str:
        return f"{base} {self.label}" if self.label else base

    def rgb(self, values: np.ndarray) -> np.ndarray:
        """(S, 3) float32 of a pass's (S, 3·groups) values."""
        if self.channels is None:
            return values[:, 3 * self.group:3 * self.group + 3]
        out = np.zeros((len(values), 3), np.float32)
        for channel, group in enumerate(self.channels):
            if group is not None:
                out[:, channel] = luminance(values[:, 3 * group:3 * group + 3])
        return out


@dataclass(frozen=True)
class NormalOptions:
    """How every target shades a surface: which normals (docs/theory.md, "Normals"),
    ``light_only``: the equation with ``Od = Os = (1, 1, 1)``, and which terms of it
    (``terms``, added up, or with ``split_terms`` one output each)."""

    normal_source: str = "FACE_AVERAGE"
    weighting: str = "UNIFORM"
    # FACE_AVERAGE within each smooth fan only (split at sharp edges and flat faces, as
    # Blender's own normals are); off is the notes' formula, one normal per vertex.
    respect_sharp: bool = False
    light_only: bool = False
    threads: int = 0  # threads of the hot passes (shading.parallel): 0 = every core; any count gives the same bake
    # FAST_PHONG's largest difference from PHONG (per channel); a triangle whose Taylor error
    # could exceed it is shaded by exact Phong (spec, "Fast Phong is error-bounded").
    fast_phong_tolerance: float = FAST_PHONG_TOLERANCE
    # The terms of the equation a bake holds (spec, "Beyond the notes"): added up, or one output each.
    terms: tuple[str, ...] = EQUATION_TERMS
    split_terms: bool = False
    # Shadows (V_l) and ambient occlusion (A) by ray casting (spec, "Beyond the notes"): off, as in the notes.
    shadows: bool = False
    ambient_occlusion: bool = False
    ao_samples: int = 16  # rays about N (2·ao_samples fixed directions over the sphere)
    ao_distance: float = 1.0  # scene units: an occluder farther than this along a ray does not occlude

    def __post_init__(self) -> None:
        _check_choice(self.normal_source, NORMAL_SOURCES, "normal source")
        _check_choice(self.weighting, WEIGHTINGS, "weighting")
        for term in self.terms:
            _check_choice(term, TERM_IDS, "term")
        object.__setattr__(self, "terms", tuple(t for t in TERM_IDS if t in set(self.terms)))  # the enum gives a set
        if not self.terms:
            raise BakeError("Choose at least one term to bake (ambient, diffuse, specular)")
        if not (isinstance(self.threads, int) and self.threads >= 0):
            raise BakeError(f"threads {self.threads} must be 0 (every core) or a number of threads")
        if not self.fast_phong_tolerance >= 0.0:  # NaN too
            raise BakeError(f"fast Phong tolerance {self.fast_phong_tolerance} must be a number of 0 or more")
        object.__setattr__(self, "ao_samples", int(self.ao_samples))
        if not 1 <= self.ao_samples <= MAX_AO_SAMPLES:
            raise BakeError(f"AO Samples {self.ao_samples} must be between 1 and {MAX_AO_SAMPLES}")
        if not (np.isfinite(self.ao_distance) and self.ao_distance > 0.0):
            raise BakeError(f"AO Distance {self.ao_distance} must be a distance above 0")
        try:
            self.outputs  # noqa: B018  (the groups of terms are checked where they are made)
        except ValueError:
            raise BakeError(
                "Occlusion is ambient occlusion's A itself, not a part of the illumination: bake it on its own, "
                "with Split Terms on, or packed into an image channel"
            ) from None

    @property
    def shading_tolerance(self) -> float:
        """FAST_PHONG's tolerance on the values as shaded (before anything scales them)."""
        return self.fast_phong_tolerance

    @property
    def outputs(self) -> Outputs:
        """The groups of terms the shading pass returns."""
        return Outputs.choose(self.terms, self.split_terms)

    @property
    def casts_rays(self) -> bool:
        """The bake needs the scene's occluders: shadows, or ``A`` (multiplying the ambient
        term, or as the Occlusion term)."""
        return self.shadows or self.ambient_occlusion or "OCCLUSION" in self.outputs

    @property
    def written(self) -> tuple[Output, ...]:
        """What is written for each object: one output per group of the pass."""
        if not self.split_terms:
            return (Output(),)
        return tuple(Output(term_entry(t).label, k) for k, t in enumerate(self.terms))


@dataclass(frozen=True)
class BakeOptions(NormalOptions):
    """What every bake target shares: the model and the name of what it writes."""

    model: str = "GOURAUD"
    name: str = ""
    scale: float = 1.0  # values are multiplied by it before they are stored (0.5: 2x overbright engines)

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_choice(self.model, MODELS, "shading model")
        if not (np.isfinite(self.scale) and self.scale >= 0.0):
            raise BakeError(f"scale {self.scale} must be a number of 0 or more")

    @property
    def shading_tolerance(self) -> float:
        """The tolerance holds for the values as stored, which ``scale`` multiplies."""
        return self.fast_phong_tolerance / self.scale if self.scale > 0.0 else np.inf

    @property
    def output_name(self) -> str:
        """The attribute or image to write: the name given, else the model's label."""
        return self.name or MODELS[self.model].label


@dataclass
class Inputs:
    """What a whole bake reads from the scene once: the objects, depsgraph and lighting
    (and, as they are first needed, the pixels of the images that textures read)."""

    objects: list
    depsgraph: object
    scene: object
    lighting: SceneLighting
    images: dict = field(default_factory=dict)  # image name → its pixels, read once per bake
    view_layer: object = None
    casters: SceneCasters | None = None  # the shadow-casting triangles, read when a bake first needs them

    def scene_casters(self) -> SceneCasters:
        """The scene's shadow-casting triangles (read once per bake; call on the main thread)."""
        if self.casters is None:
            self.casters = read_casters(self.scene, self.view_layer, self.depsgraph)
        return self.casters


def gather(context, objects: list) -> Inputs:
    """The inputs of a bake of ``objects`` in ``context`` (call in object mode)."""
    depsgraph = context.evaluated_depsgraph_get()
    lighting = read_lighting(context.scene, context.view_layer, depsgraph)
    return Inputs(objects, depsgraph, context.scene, lighting, view_layer=context.view_layer)


def mesh_objects(objects) -> tuple[list, list]:
    """Split a selection into mesh objects and the names of the others."""
    meshes = [o for o in objects if o.type == "MESH"]
    others = [o.name for o in objects if o.type != "MESH"]
    return meshes, others


class Stopwatch:
    """Seconds per pipeline stage, so ``make bench`` reports where a bake's time goes.

    One clock per object (or group of objects shaded together): each lap charges the time
    since the last one to a stage. Time its object spent waiting while others were worked
    on (a bake shades every object before it writes any) belongs to none of its stages:
    :meth:`resume` before its next stage starts. A bake reports its own wall time, not
    the sum of its objects' clocks."""

    def __init__(self) -> None:
        self.stages: dict[str, float] = {}
        self._last = time.perf_counter()

    def add(self, stage: str, seconds: float) -> None:
        """Charge ``seconds`` measured elsewhere (a share of work done for several objects at once)."""
        self.stages[stage] = self.stages.get(stage, 0.0) + seconds

    def resume(self) -> None:
        """Start the next lap now: the time since the last one was another object's."""
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.stages[stage] = self.stages.get(stage, 0.0) + now - self._last
        self._last = now

    def split(self, *parts: tuple[str, float]) -> None:
        """Share the time since the last lap among stages in proportion to the seconds
        their work took (measured on worker threads, whose seconds overlap): the stages
        still add up to the wall-clock time."""
        now = time.perf_counter()
        elapsed, work = now - self._last, sum(seconds for _, seconds in parts)
        for stage, seconds in parts:
            share = elapsed * seconds / work if work > 0 else elapsed / len(parts)
            self.stages[stage] = self.stages.get(stage, 0.0) + share
        self._last = now

    @property
    def total(self) -> float:
        return sum(self.stages.values())

def check_viewer(obj, lighting: SceneLighting, outputs: Outputs, arrays: read.ObjectArrays | None = None) -> None:
    """A specular term needs ``V``: refuse a bake without a camera when it holds the specular
    term and a face has ks > 0 under a light that lights the object (light linking). The
    faces' materials come from ``arrays`` when the mesh was read already, else from the
    object's material slots (no mesh arrays read)."""
    own = lighting.for_object(obj)  # the lights that light it (light linking)
    if own.viewer is not None:
        return
    if arrays is not None:
        materials, rows = arrays.materials, arrays.mesh.face_material
    else:
        materials, rows = read.read_materials(obj, read.face_material_indices(obj.data))
    if needs_viewer(outputs, materials, rows, own):
        no_material = all(slot.material is None for slot in obj.material_slots)
        raise BakeError(specular_viewer_error(lighting.viewer_problem or "The scene has no camera", obj.name, no_material))


def check_writable(obj) -> None:
    """Refuse a mesh whose edits would not be saved: linked, or a library override."""
    problem = unwritable(obj)
    if problem:
        raise BakeError(problem)


def check_single_users(objects: list, what: str) -> None:
    """Refuse objects that share a mesh: the mesh holds one ``what`` (a lighting, a set of
    normals), not one per object, and each object sees it from elsewhere."""
    users: dict[str, list[str]] = {}
    for obj in objects:
        users.setdefault(obj.data.name, []).append(obj.name)
    shared = {mesh: names for mesh, names in users.items() if len(names) > 1}
    if shared:
        mesh, names = next(iter(shared.items()))
        raise BakeError(
            f"{', '.join(repr(n) for n in names)} share the mesh '{mesh}', which holds one {what} for all of "
            "them: select one of them, or give each its own mesh (Object → Relations → Make Single User)"
        )


def check_finite(obj, arrays: read.ObjectArrays) -> None:
    """Refuse positions that are NaN or infinite: they would spread NaN through the bake."""
    # One sum first: it is finite when every position is (float64 sums of positions cannot
    # overflow short of ~1e300): 1.5–2.3 ms against 2.8–3.3 ms for the per-vertex test at 1M.
    if np.isfinite(arrays.mesh.points.sum()):
        return
    bad = int(np.count_nonzero(~np.isfinite(arrays.mesh.positions).all(axis=1)))
    if bad:
        raise BakeError(
            f"'{obj.name}' has {bad:,} vertex position{'s that are' if bad > 1 else ' that is'} not a finite "
            "number (NaN or infinite): fix or delete them first"
        )


def check_not_instances(obj, depsgraph, mesh) -> None:
    """Refuse an object whose evaluated geometry is only instances (Geometry Nodes'
    Instance on Points without Realize Instances): its evaluated mesh is empty and the
    shapes are instances the depsgraph lists under it, which have no mesh to shade."""
    if len(mesh.polygons):
        return
    original = obj.original
    for instance in depsgraph.object_instances:
        if instance.is_instance and instance.parent is not None and instance.parent.original == original:
            raise BakeError(
                f"'{obj.name}' outputs instances (Geometry Nodes): add a Realize Instances node to bake it"
            )


def blender_angle_normals(arrays: read.ObjectArrays, mesh) -> np.ndarray | None:
    """World-space ANGLE vertex normals from Blender's own ``vertex_normals``, where they are
    the spec's: Blender weights each face's Newell normal by its corner angle, as ANGLE does.
    Not where they differ (docs/crosschecks.md): a world matrix that is not a similarity
    changes angles; a mesh with custom normals has for "face normals" the mean of each
    face's custom corner normals (beetle.obj, an OBJ with normals: exactly that, to the last
    bit), and its vertex normals follow them; and a face of zero area by the spec's test has
    no normal and no vote, where Blender gives it one ((0, 0, 1) when Newell's sum is exactly
    zero; a float32 normal of arbitrary direction, weighted by an angle near π at its middle
    vertex, for a sliver). None: use the numpy path."""
    if not read.is_similarity(arrays.matrix) or mesh.has_custom_normals or has_zero_area_face(arrays.mesh):
        return None
    return read.normals_to_world(read.blender_vertex_normals(mesh), arrays.matrix)


@dataclass(frozen=True, eq=False)
class ObjectSurface:
    """One object ready to shade: the core's surface and where it came from; ``notes``
    are warnings for the bake's report (Base Colors the add-on cannot read, by node)."""

    obj: object
    mesh: object  # the evaluated bpy Mesh
    arrays: read.ObjectArrays
    surface: Surface
    notes: tuple[str, ...] = ()


def prepare_surface(
    obj,
    inputs: Inputs,
    options: NormalOptions,
    *,
    smooth: bool = True,
    triangles: bool = False,
    clock: Stopwatch | None = None,
    mesh=None,
    after_read: Callable[[object, np.ndarray | None], object] | None = None,
) -> ObjectSurface:
    """Read ``obj`` into a :class:`Surface`: arrays in world space, materials, the viewer
    check, and the normals its models need (``smooth``: vertex or corner normals, not
    only face normals); ``triangles`` adds Blender's loop triangles for samples inside
    them. ``mesh`` defaults to the evaluated mesh (modifiers applied). ``after_read(mesh,
    triangle corners)`` is called once the arrays are read, before the normals: work that
    needs only the mesh (the image target's UV raster) starts there."""
    clock = clock or Stopwatch()
    mesh = read.evaluated_mesh(obj, inputs.depsgraph) if mesh is None else mesh
    check_not_instances(obj, inputs.depsgraph, mesh)
    mesh_normals = smooth and options.normal_source == "MESH"
    arrays = read.read_object(obj, mesh, corner_normals=mesh_normals)
    check_finite(obj, arrays)
    check_viewer(obj, inputs.lighting, options.outputs, arrays)
    triangle_corners = triangle_face = None
    if triangles:
        triangle_corners, triangle_face = images.triangles(mesh)
    row_materials, _ = read.row_materials(obj)
    surface_textures, notes = textures.surface_textures(obj, row_materials, mesh, arrays.mesh, inputs.images)
    if after_read is not None:
        after_read(mesh, triangle_corners)
    clock.lap("read arrays")
    faces = normals = None  # FLAT's face normals are its own set-up: the surface computes them on use
    shaded = arrays.mesh
    if smooth and not mesh_normals and not options.respect_sharp and options.weighting == "ANGLE":
        normals = blender_angle_normals(arrays, mesh)  # Blender's C++, where it computes the spec's normals
    if normals is None and smooth and not mesh_normals:
        if options.respect_sharp:  # a normal per smooth fan: the surface's corner normals
            faces = face_normals(arrays.mesh)
            fans = smooth_fans(arrays.mesh, *read.read_sharpness(mesh))
            corners = fan_normals(arrays.mesh, fans, options.weighting, faces, fallback=arrays.fallback_normals)
            shaded = replace(arrays.mesh, corner_normals=corners)
        else:
            # Face normals only into the vertex sums: no smooth model reads them afterwards.
            normals, _ = vertex_normals(arrays.mesh, options.weighting, fallback=arrays.fallback_normals)
    clock.lap("normals")
    if options.light_only:  # Od = Os = 1: no texture either
        materials, surface_textures = arrays.materials.light_only(), None
    else:
        materials = arrays.materials
    lighting = inputs.lighting.for_object(obj)
    given = None
    if options.casts_rays:
        given, ray_notes = cast_factors(inputs, options, lighting)
        notes = [*notes, *ray_notes]
        clock.lap("shadow set-up")
    surface = Surface(
        shaded, materials, lighting, normals, triangle_corners, triangle_face, faces, surface_textures,
        options.shading_tolerance, options.outputs, given,
    )
    return ObjectSurface(obj, mesh, arrays, surface, tuple(notes))


def cast_factors(inputs: Inputs, options: NormalOptions, lighting: Lighting) -> tuple[CastFactors, list[str]]:
    """Shadows' and ambient occlusion's factors for a surface lit by ``lighting`` (the
    object's own lights), and the notes for the report: the scene's occluders, each light's
    ray family (its blockers, its own Cast Shadow), the light sizes hard shadows ignore."""
    casters = inputs.scene_casters()
    scene = inputs.lighting
    index = {id(light): i for i, light in enumerate(scene.lighting.lights)}
    own = [index[id(light)] for light in lighting.lights]

    def setting(values: list, i: int, default):
        return values[i] if i < len(values) else default

    shadows = [setting(scene.shadows, i, LightShadow()) for i in own]
    casting = [options.shadows and shadow.casts for shadow in shadows]
    families = tuple(casters.family(i, light, setting(scene.links, i, LightLinks()), on)
                     for i, light, on in zip(own, lighting.lights, casting, strict=True))
    occlusion = None
    if options.ambient_occlusion or "OCCLUSION" in options.outputs:
        occlusion = Occlusion(casters.occluders, options.ao_samples, options.ao_distance, options.ambient_occlusion,
                              "OCCLUSION" in options.outputs)
    notes = list(casters.notes)
    note = radius_note([setting(scene.light_names, i, "light") for i in own], shadows, casting)
    if note:
        notes.append(note)
    return CastFactors(lighting, families, occlusion, casters.occluders), notes


def bake_notes(prepared: list[ObjectSurface]) -> tuple[str, ...]:
    """The notes of several objects' surfaces, each said once, in order."""
    return tuple(dict.fromkeys(note for p in prepared for note in p.notes))
