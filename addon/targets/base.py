"""The seam between a bake and where it goes: a target supplies the samples and the writer.

Every target is a :class:`Target`: its options type, and ``steps(inputs, options)``, a
generator that yields the fraction done and returns the target's results. The steps
check everything before they write anything, so closing the generator early (Esc in
the UI) leaves the user's data as it was. :func:`run` drives the steps to the end.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Generator
from dataclasses import dataclass, fields
from typing import Any

from ..shading import heap, parallel
from ..shading.equation import EQUATION_TERMS
from ..surface import Inputs

Steps = Generator[float, None, Any]
Progress = Callable[[float], None]
Report = tuple[str, str]  # ("INFO" | "WARNING" | "ERROR", message), as Operator.report takes them


@dataclass(frozen=True)
class Target:
    """One place a bake can go: a colour attribute, an image texture, the preview sheet."""

    id: str
    label: str
    description: str
    options: type
    steps: Callable[[Inputs, Any], Steps]
    reports: Callable[[Any, Any], list[Report]]

    def __post_init__(self) -> None:
        # Every target's steps run with their options' thread count (shading.parallel), on a settled heap.
        object.__setattr__(self, "steps", _with_threads(self.steps))

    def make_options(self, values: Callable[[str], Any]):
        """This target's options, each field read by name through ``values`` (an operator's getattr)."""
        return self.options(**{f.name: values(f.name) for f in fields(self.options)})


def _with_threads(steps: Callable[[Inputs, Any], Steps]) -> Callable[[Inputs, Any], Steps]:
    """``steps`` with the options' ``threads`` set for the passes from its start to its end,
    its temporaries served from memory the process keeps (``shading.heap``)."""

    @functools.wraps(steps)
    def threaded(inputs: Inputs, options) -> Steps:
        heap.settle()
        with parallel.using(getattr(options, "threads", 0)):
            return (yield from steps(inputs, options))

    return threaded


class Timed:
    """A result whose ``stages`` hold seconds per pipeline stage."""

    stages: dict[str, float]

    @property
    def seconds(self) -> float:
        return sum(self.stages.values())


def run(target: Target, inputs: Inputs, options, progress: Progress | None = None):
    """Drive ``target``'s steps to the end; returns its results."""
    return finish(target.steps(inputs, options), progress)


def finish(steps: Steps, progress: Progress | None = None):
    """Drive ``steps`` to the end, passing each fraction to ``progress``; returns their result."""
    while True:
        try:
            fraction = next(steps)
        except StopIteration as finished:
            return finished.value
        if progress is not None:
            progress(fraction)


def scaled(steps: Steps, done: int, total: int) -> Steps:
    """One part's fractions as fractions of the whole; returns what ``steps`` returns."""
    while True:
        try:
            fraction = next(steps)
        except StopIteration as finished:
            return finished.value
        yield (done + fraction) / total


def describe_byte_cost(clipped: float, worst: float) -> str:
    """What 8-bit storage cost, for a report: the share of values clipped and the largest error."""
    return f"{100 * clipped:.2f} % of values clipped to 0–1, largest quantisation error {worst:.2g}"


def describe_terms(options) -> str:
    """What of the equation a bake holds, for its report: nothing to say for the full
    illumination; ' (diffuse + specular)', ' (split: ambient, diffuse, specular)', ' (packed:
    R diffuse, G specular, B ambient)' otherwise."""
    packed = getattr(options, "packing", False)
    if packed:
        return " (packed: " + ", ".join(f"{c} {t.lower()}" for c, t in zip("RGB", options.packed_terms, strict=True)
                                        if t != "NONE") + ")"
    names = [t.lower() for t in options.terms]
    if options.split_terms:
        return f" (split: {', '.join(names)})"
    return "" if tuple(options.terms) == EQUATION_TERMS else f" ({' + '.join(names)})"


def describe_rays(options) -> str:
    """What a bake casts rays for, for its report: '' without shadows or ambient occlusion,
    else ' with shadows and ambient occlusion (16 rays within 1 m)' and the like."""
    parts = ["shadows"] if getattr(options, "shadows", False) else []
    occlusion = getattr(options, "ambient_occlusion", False) or "OCCLUSION" in getattr(options, "terms", ())
    if occlusion:
        parts.append(f"ambient occlusion ({plural(options.ao_samples, 'ray')} within {options.ao_distance:.3g})")
    return f" with {' and '.join(parts)}" if parts else ""


def plural(count: int, word: str, words: str | None = None) -> str:
    """``1 object``, ``3 objects``; ``words`` for irregular plurals (``vertices``)."""
    return f"{count:,} {word if count == 1 else (words or word + 's')}"
