"""The image benchmark: the four models' image bakes at 1024² and 4096² against Cycles'
image bake on the UV sphere, their stages, and the peak memory of a 4096² bake.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType

import bpy
import numpy as np
from harness import (
    GATHER,
    REST,
    BenchError,
    Case,
    addon_module,
    interleaved_runs,
    make_cold,
    median_of,
    progress,
    run_operator,
    stage_runs,
)
from memory import peak_memory_mib
from scene import add_sphere_object, new_material, remove_object


@dataclass(frozen=True)
class ImageRuns:
    """How often each bake runs at one image size (4096² bakes take seconds: fewer runs)."""

    ours: int
    cycles: int
    stages: int
    warmup: bool  # one untimed round first; at 4096² the 1024² rounds have warmed up already


SPHERE = (384, 256)  # segments, rings: 98,304 faces, as primitive_uv_sphere_add(384, 256)
IMAGE_MODELS = {"FLAT": "flat", "GOURAUD": "Gouraud", "PHONG": "Phong", "FAST_PHONG": "fast Phong"}
# Cycles takes ~0.7 s at 1024² and ~23 s at 4096²: one run there keeps `make bench` under 2 min.
IMAGE_SIZES = {
    1024: ImageRuns(ours=3, cycles=3, stages=3, warmup=True),
    4096: ImageRuns(ours=3, cycles=1, stages=2, warmup=False),  # 3: a median that is one run, not the mean of two
}
IMAGE_MARGIN = 16  # the operator's default; Cycles' scene.render.bake.margin is set to it too
MEMORY_SIZE = 4096
MEMORY_MODELS = ("PHONG", "FAST_PHONG")
# A model's own work in the image target's stages: its per-surface set-up (fast Phong's Taylor
# coefficients, Gouraud's vertex lighting, FLAT's face normals and colours) and its per-texel
# shading. Every other stage is the same work for every model. A stage in neither list stops
# the bench: say here which it is, rather than let it fall silently on either side.
OWN_STAGES = ("model set-up", "shading")
SHARED_STAGES = (GATHER, "read arrays", "normals", "raster", "store texels", "margin", "write image", "save file", REST)
WORK = ("own work", "shared")
WARM = "phong warm"  # a Phong bake right after another of the same mesh and size: the raster cache serves it  # the parts of a whole bake, in the report and the JSON


def cycles_image_node(material):
    """An Image Texture node, active in ``material``: Cycles bakes IMAGE_TEXTURES into it."""
    nodes = material.node_tree.nodes
    node = nodes.new("ShaderNodeTexImage")
    nodes.active = node
    return node


def cycles_image(size: int):
    return bpy.data.images.new(f"Cycles {size}", size, size, alpha=True, float_buffer=True)


def size_images(names: list[str], size: int) -> None:
    """Our images at ``size``² before the timed runs, as Cycles' image is: every timed run of
    either then bakes into an image of the right size, and no run pays for a resize."""
    for name in names:
        image = bpy.data.images.get(name)
        if image is None:
            image = bpy.data.images.new(name, size, size, alpha=True, float_buffer=True)
        elif tuple(image.size) != (size, size):
            image.generated_width, image.generated_height = size, size
        # A resize only drops the pixel buffer; reading the length generates it now.
        len(image.pixels)


def ours_image(model: str, size: int) -> Callable[[], None]:
    """The operator's image bake (cold or warm as the case's ``before`` makes it)."""
    return lambda: run_operator(
        bpy.ops.shading_models.bake, target="IMAGE", model=model, resolution=size, margin=IMAGE_MARGIN
    )


def cycles_image_bake() -> None:
    run_operator(bpy.ops.object.bake, type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES")


def image_stage_breakdown(addon: ModuleType, obj, size: int, runs: ImageRuns) -> tuple[dict, dict[str, int]]:
    """Seconds per stage of the installed add-on's image target for every model (model → stage
    → runs), interleaved round by round as the operator's runs are; and the texels covered and
    grown by the margin."""
    base = addon_module(addon, "addon.targets.base")
    target = addon_module(addon, "addon.targets.image")
    bakes = {
        model.lower(): functools.partial(
            base.run, target.TARGET, options=target.ImageOptions(model=model, resolution=size, margin=IMAGE_MARGIN)
        )
        for model in IMAGE_MODELS
    }
    stages, last = stage_runs(addon, [obj], bakes, runs.stages, runs.warmup, before=make_cold(addon, obj.data))
    first = last["flat"][0]
    return stages, {"covered": first.covered, "margin": first.margin}


def output_names(addon: ModuleType, obj) -> dict[str, str]:
    """The image each model's bake of ``obj`` writes, by the add-on's own rule ('<Model>_<object>')."""
    target = addon_module(addon, "addon.targets.image")
    return {model: target.image_groups([obj], target.ImageOptions(model=model))[0][0] for model in IMAGE_MODELS}


def split_work(stages: dict[str, list[float]]) -> dict[str, list[float]]:
    """Per run of one model (stage → runs): its own work (OWN_STAGES), the shared stages,
    and the whole bake (their sum). Medians are taken of these per-run sums, so the parts
    come from the same runs."""
    unknown = [name for name in stages if name not in OWN_STAGES + SHARED_STAGES]
    if unknown:
        raise BenchError(f"the image target's stages {unknown} are neither own work nor shared: add them to "
                         "OWN_STAGES or SHARED_STAGES in bench/image.py")
    missing = [name for name in OWN_STAGES if name not in stages]
    if missing:
        raise BenchError(f"the image target no longer clocks {missing} (its stages: {list(stages)})")
    own = [sum(run) for run in zip(*(stages[name] for name in OWN_STAGES), strict=True)]
    whole = [sum(run) for run in zip(*stages.values(), strict=True)]
    return {"own work": own, "shared": [w - o for w, o in zip(whole, own, strict=True)], "whole bake": whole}


def check_images(names: dict[str, str], size: int) -> dict[str, float]:
    """Every bake filled a size² image with something plausible (mean RGB > 0), by image name."""
    means = {}
    for name in [*names.values(), f"Cycles {size}"]:
        image = bpy.data.images.get(name)
        if image is None or tuple(image.size) != (size, size):
            raise BenchError(f"after the {size}² bakes, there is no {size}×{size} image '{name}'")
        pixels = np.empty(size * size * 4, np.float32)
        image.pixels.foreach_get(pixels)
        means[name] = float(pixels.reshape(-1, 4)[:, :3].mean())
        if not means[name] > 0.0:
            raise BenchError(f"the image '{name}' is black everywhere (mean {means[name]}): the bake did nothing")
    return means


def image_memory(names: dict[str, str], size: int) -> tuple[dict[str, float], str]:
    """Peak memory above baseline of one operator bake per MEMORY_MODELS, each into a new image.

    The model's image is removed first: a bake's cost includes the image it creates (a
    4096² float image is 256 MiB), not only its temporaries.
    """
    peaks, method = {}, ""
    for model in MEMORY_MODELS:
        image = bpy.data.images.get(names[model])
        if image is not None:
            bpy.data.images.remove(image)
        peaks[model.lower()], method = peak_memory_mib(ours_image(model, size))
    return peaks, method


@dataclass
class ImageSizeResult:
    size: int
    runs: dict[str, list[float]]  # the operator per model ("phong", …) and "cycles"
    stage_runs: dict[str, dict[str, list[float]]]  # model → image-target stage → runs
    texels: dict[str, int]  # covered by the UV triangles, and grown by the margin
    image_means: dict[str, float]  # mean RGB of each image after the bakes
    medians: dict[str, float] = field(init=False)
    stage_medians: dict[str, dict[str, float]] = field(init=False)
    work_medians: dict[str, dict[str, float]] = field(init=False)  # model → own work | shared | whole bake

    def __post_init__(self) -> None:
        self.medians = median_of(self.runs)
        self.stage_medians = {model: median_of(stages) for model, stages in self.stage_runs.items()}
        self.work_medians = {model: median_of(split_work(stages)) for model, stages in self.stage_runs.items()}

    def fast_over_phong(self) -> dict[str, float]:
        """Fast Phong's time over Phong's: their own work, their whole bakes (the stages' sum
        and the operator's)."""
        fast, phong = self.work_medians["fast_phong"], self.work_medians["phong"]
        return {
            "own_work": fast["own work"] / phong["own work"],
            "whole_bake": fast["whole bake"] / phong["whole bake"],
            "operator": self.medians["fast_phong"] / self.medians["phong"],
        }

    @property
    def ratios(self) -> dict[str, float]:
        """How many times faster each model's bake is than Cycles'."""
        return {model.lower(): self.medians["cycles"] / self.medians[model.lower()] for model in IMAGE_MODELS}


@dataclass
class ImageBench:
    mesh: dict[str, object]  # counts and build time of the sphere
    sizes: list[ImageSizeResult]
    memory_mib: dict[str, float]  # 4096² operator bake per model, above the baseline
    memory_method: str

    def at(self, size: int) -> ImageSizeResult:
        return next(r for r in self.sizes if r.size == size)


def bench_image_size(addon: ModuleType, obj, node, names: dict[str, str], size: int, runs: ImageRuns) -> ImageSizeResult:
    node.image = cycles_image(size)  # set up outside the timing, as our images are by size_images
    size_images(list(names.values()), size)
    progress(f"image {size}²: timing the operator per model and Cycles")
    cold = make_cold(addon, obj.data)  # every target is for a cold bake: no cached layout, no cached normals
    cases = {model.lower(): Case(ours_image(model, size), runs.ours, before=cold) for model in IMAGE_MODELS}
    cases[WARM] = Case(ours_image("PHONG", size), runs.ours)  # the layout of the run before, from the cache
    cases["cycles"] = Case(cycles_image_bake, runs.cycles)
    times = interleaved_runs(cases, runs.warmup)
    progress(f"image {size}²: timing the image target's stages per model")
    stage_runs, texels = image_stage_breakdown(addon, obj, size, runs)
    return ImageSizeResult(size, times, stage_runs, texels, check_images(names, size))


def bench_images(addon: ModuleType) -> ImageBench:
    start = time.perf_counter()
    obj = add_sphere_object("Sphere", *SPHERE, new_material("Bench image"))
    build_s = time.perf_counter() - start
    mesh = obj.data
    mesh.calc_loop_triangles()
    info = {
        "segments": SPHERE[0],
        "rings": SPHERE[1],
        "vertices": len(mesh.vertices),
        "faces": len(mesh.polygons),
        "corners": len(mesh.loops),
        "triangles": len(mesh.loop_triangles),
        "build_s": build_s,
        "built": "numpy arrays through foreach_set, UVs as the FLOAT2 corner attribute 'UVMap'; shade smooth",
    }
    progress(f"image: UV sphere of {info['faces']:,} faces built in {build_s:.2f} s")
    node = cycles_image_node(mesh.materials[0])
    scene = bpy.context.scene
    scene.render.bake.margin = IMAGE_MARGIN
    names = output_names(addon, obj)
    sizes = [bench_image_size(addon, obj, node, names, size, runs) for size, runs in IMAGE_SIZES.items()]
    progress(f"image: peak memory of {MEMORY_SIZE}² bakes")
    memory, method = image_memory(names, MEMORY_SIZE)
    remove_object(obj)
    return ImageBench(info, sizes, memory, method)
