"""The colour-attribute target (vertex colours):

    mesh & scene (bpy) → arrays → samples (vertices | face corners) → model → illumination
    → writer (colour attribute)

Each model lights the mesh at its vertices (``ShadingModel.at_vertices``): FLAT one value
per face on the CORNER domain, the others one per vertex (POINT) or per corner where a
vertex needs several. An object that fails is reported and writes nothing.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass

import numpy as np

from ..blender import gltf, write
from ..blender import scene as read
from ..errors import BakeError
from ..shading.color import byte_cost
from ..shading.models import MODELS
from ..surface import (
    BakeOptions,
    Inputs,
    Stopwatch,
    check_not_instances,
    check_single_users,
    check_writable,
    prepare_surface,
)
from . import memory
from .base import Report, Steps, Target, Timed, describe_byte_cost, describe_rays, describe_terms, plural


@dataclass(frozen=True)
class AttributeOptions(BakeOptions):
    color_type: str = "FLOAT_COLOR"
    preview_material: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.color_type not in write.COLOR_TYPES:
            raise BakeError(f"'{self.color_type}' is not a colour type: one of {', '.join(write.COLOR_TYPES)}")


@dataclass(frozen=True)
class AttributeResult(Timed):
    object_name: str
    attribute: str
    domain: str
    samples: int
    stages: dict[str, float]
    notes: tuple[str, ...] = ()
    attributes: tuple[str, ...] = ()  # every attribute written (split terms: one per term)


@dataclass(frozen=True)
class AttributeBake:
    """The objects baked, and one message for each that failed."""

    results: list[AttributeResult]
    failures: list[str]
    byte_cost: tuple[float, float] | None = None  # BYTE_COLOR: (share clipped, largest 8-bit error)
    # FLOAT_COLOR: per attribute written (split terms: one each), (name, values above 1, values, largest)
    above_one: tuple[tuple[str, int, int, float], ...] | None = None
    # Wall seconds of the whole bake, its checks to the last attribute written: what the user
    # waited for (the objects' ``stages`` hold only each one's own work).
    seconds: float = 0.0


@dataclass(frozen=True)
class ShadedObject:
    """One object lit at its vertices (nothing written yet): per output, its colours."""

    obj: object
    domain: str
    colors: list[np.ndarray]  # (V or L, 3) float32 per output of the bake
    clock: Stopwatch
    notes: tuple[str, ...]


def attribute_names(options: AttributeOptions) -> list[str]:
    """The attribute each output of the bake is written to."""
    return [output.name(options.output_name) for output in options.written]


def shade_object(obj, inputs: Inputs, options: AttributeOptions) -> ShadedObject:
    """Light one mesh object at its vertices (nothing written), with the surface's notes."""
    clock = Stopwatch()
    check_writable(obj)
    for name in attribute_names(options):
        write.check_attribute_name(obj.data, name)
    evaluated = read.evaluated_mesh(obj, inputs.depsgraph)
    check_not_instances(obj, inputs.depsgraph, evaluated)
    if not read.same_topology(obj, evaluated):
        raise BakeError(read.topology_error(obj))
    clock.lap("checks")
    model = MODELS[options.model]
    prepared = prepare_surface(obj, inputs, options, smooth=model.smooth, clock=clock, mesh=evaluated)
    values = model.at_vertices(prepared.surface)
    colors = [output.rgb(values.colors) for output in options.written]
    if options.scale != 1.0:
        colors = [c * np.float32(options.scale) for c in colors]
    clock.lap("shading")
    notes = prepared.notes
    sharers = write.mesh_sharers(obj)
    if sharers:
        notes = (*notes, write.shared_mesh_note(obj, sharers, attribute_names(options)))
    return ShadedObject(obj, values.domain, colors, clock, notes)


def shade(inputs: Inputs, options: AttributeOptions) -> Steps:
    """Light every object, yielding the fraction done; returns the :class:`ShadedObject`
    list and one message for each object that failed."""
    shaded, failures = [], []
    for index, obj in enumerate(inputs.objects):
        try:
            shaded.append(shade_object(obj, inputs, options))
        except BakeError as error:
            failures.append(str(error))
        except Exception as error:  # keep Blender running; say what failed
            traceback.print_exc()
            failures.append(f"'{obj.name}' failed: {type(error).__name__}: {error}")
        yield (index + 1) / max(len(inputs.objects), 1)
    return shaded, failures


def commit(shaded: list[ShadedObject], options: AttributeOptions, started: float | None = None) -> AttributeBake:
    """Write every object's attributes: staged under temporary names first, so a failure
    leaves none of them written. ``started``: the bake's ``perf_counter()`` at its start."""
    names = attribute_names(options)
    staged: list[list] = []
    try:
        for item in shaded:
            item.clock.resume()  # its staging is its own "write", not the other objects' lighting
            staged.append([])
            for name, colors in zip(names, item.colors, strict=True):
                staged[-1].append(write.StagedAttribute(item.obj.data, name, item.domain, colors, options.color_type))
            item.clock.lap("write")
    except BaseException:
        for attribute in (a for each in staged for a in each):
            attribute.discard()
        raise
    cost = bright = None
    if options.color_type == "BYTE_COLOR":
        cost = byte_cost(np.concatenate([c for item in shaded for c in item.colors]))
    else:
        bright = tuple((name, *gltf.values_above_one([item.colors[k] for item in shaded]))
                       for k, name in enumerate(names))
    results = []
    for item, attributes in zip(shaded, staged, strict=True):
        item.clock.resume()
        written = tuple(attribute.commit().name for attribute in attributes)
        if options.preview_material:
            write.show_preview(item.obj, write.preview_material())
        item.clock.lap("write")
        results.append(AttributeResult(item.obj.name, written[0], item.domain, len(item.colors[0]), item.clock.stages,
                                       item.notes, written))
    return AttributeBake(results, [], cost, bright, 0.0 if started is None else time.perf_counter() - started)


def surely_one_per_vertex(obj, options: AttributeOptions) -> bool:
    """True when the bake will surely write one value per vertex (the POINT domain: a smooth
    model, face-averaged normals, at most one material and no image texture in it), for the
    memory estimate; False when it may need a value per corner."""
    if not MODELS[options.model].smooth or options.normal_source == "MESH" or options.respect_sharp:
        return False
    materials = [slot.material for slot in obj.material_slots if slot.material is not None]
    if len(obj.material_slots) > 1:
        return False
    return not any(m.node_tree is not None and any(n.type == "TEX_IMAGE" for n in m.node_tree.nodes) for m in materials)


def steps(inputs: Inputs, options: AttributeOptions) -> Steps:
    """Light every object, yielding the fraction done; then, only if all succeeded, write
    all their attributes. Returns an :class:`AttributeBake`: a failing object is named and
    nothing is written."""
    started = time.perf_counter()
    check_single_users(inputs.objects, "lighting in its colour attribute")
    meshes = [(len(obj.data.vertices), len(obj.data.loops)) for obj in inputs.objects]
    memory.check(
        memory.attribute_bake_bytes(meshes, len(options.written), all(surely_one_per_vertex(obj, options) for obj in inputs.objects)),
        f"A colour bake of {plural(sum(v for v, _ in meshes), 'vertex', 'vertices')}", "bake fewer objects at once",
    )
    memory.check_rays(inputs, options)
    shaded, failures = yield from shade(inputs, options)
    if failures:
        if shaded:
            were = "was" if len(shaded) == 1 else "were"
            failures.append(f"Nothing was written: {plural(len(shaded), 'object')} that could be baked {were} left as "
                            f"{'it was' if len(shaded) == 1 else 'they were'}")
        return AttributeBake([], failures)
    return commit(shaded, options, started)


def reports(bake: AttributeBake, options: AttributeOptions) -> list[Report]:
    lines: list[Report] = [("ERROR", message) for message in bake.failures]
    baked = bake.results
    if not baked:
        return lines
    lines += [("WARNING", note) for note in dict.fromkeys(n for r in baked for n in r.notes)]
    model = MODELS[options.model]
    values = sum(r.samples for r in baked)
    seconds = bake.seconds
    domains = "/".join(sorted({r.domain.lower() for r in baked}))
    into = ", ".join(f"'{name}'" for name in baked[0].attributes or (baked[0].attribute,))
    text = (
        f"Baked {model.label}{describe_terms(options)}{describe_rays(options)} into {into} on {plural(len(baked), 'object')} "
        f"({plural(values, domains + ' value')}, {seconds:.2f} s)"
    )
    if bake.byte_cost is not None:
        text += "; 8-bit: " + describe_byte_cost(*bake.byte_cost)
    if model.vertex_colors_as:
        text += (
            f". {model.label} on vertex colours equals {MODELS[model.vertex_colors_as].label} (it is evaluated at "
            "the vertices); bake to an image for per-pixel shading"
        )
    lines.append(("INFO", text))
    for name, above, total, top in bake.above_one or ():
        if not above:
            continue
        lines.append(("WARNING", (
            f"{above:,} of {total:,} values of '{name}' are above 1 (up to {top:.3g}): the float "
            "attribute keeps them, but the screen and engines show 1 there, and a glTF export clamps them to 1 "
            "(glTF holds vertex colours in 0–1); lower the lights or ks, or set Scale below 1, to keep the highlights"
        )))
    return lines


TARGET = Target(
    "VERTEX_COLORS", "Colour Attribute", "Bake into a colour attribute (vertex colours) of the mesh",
    AttributeOptions, steps, reports,
)
