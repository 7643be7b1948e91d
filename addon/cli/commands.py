"""The subcommand table: which operator each subcommand runs, and how its options differ.

bpy is imported only when an operator is looked up: the batch parent of
``bin/shading-models`` needs the names alone, without Blender.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

# Operator properties that a command line cannot express.
_SKIPPED_TYPES = {"POINTER", "COLLECTION"}


@dataclass(frozen=True)
class Command:
    """One subcommand: the operator it runs and how its options differ from the operator's."""

    name: str
    operator: str  # "shading_models.bake"
    help: str
    renames: Mapping[str, str] = field(default_factory=dict)  # property → option name (without --)
    # Called with the operator's keyword arguments and the objects about to be selected,
    # just before the operator runs: the place for side work (folders to create …).
    prepare: Callable[[dict, list], None] | None = None
    notes: Mapping[str, str] = field(default_factory=dict)  # property → what the command line adds
    # Whether it works on selected objects (--objects); an image export would not.
    uses_objects: bool = True
    # Called with the operator's keyword arguments before the file is opened: a message
    # when they do not go together (exit 2), else None.
    check: Callable[[dict, Command], str | None] | None = None
    # Whether --output is a pattern the operator fills per object ({object}, {model}): the
    # files a run wrote are then found by its objects' names (written.py).
    outputs_by_object: bool = False
    # Whether the command reads image files (textures): their content is then part of what
    # --skip-done compares (manifest.py); normals reads geometry only.
    reads_images: bool = True

    def operator_function(self):
        import bpy

        module, name = self.operator.split(".")
        return getattr(getattr(bpy.ops, module), name)

    def properties(self) -> list | None:
        """The operator's RNA properties as the command line reads them (``snapshot.Property``),
        or None when the operator is not registered. A property without hard limits whose
        values the operator checks itself (its class's ``checked_ranges``: Blender would clamp
        a script's value to a hard limit without a word) takes the checked range as its own."""
        import bpy

        from .snapshot import of_rna

        function = self.operator_function()
        try:
            rna = function.get_rna_type()
        except (KeyError, AttributeError, RuntimeError):
            return None
        ranges = getattr(getattr(bpy.types, function.idname(), None), "checked_ranges", {})
        # Hidden properties (a file browser's filter_glob …) are no user options.
        return [
            of_rna(p, ranges.get(p.identifier)) for p in rna.properties
            if p.identifier != "rna_type" and p.type not in _SKIPPED_TYPES and not p.is_hidden
        ]


def target_options(kwargs: dict, command: Command) -> str | None:
    """``bake``: an option that only one target reads (``--resolution`` of ``--target image``,
    ``--color-type`` of colour attributes), given for another target, is an error, not
    ignored. Which target reads which option comes from the targets' option types."""
    from dataclasses import fields

    from ..targets import BAKE_TARGETS

    rna = command.operator_function().get_rna_type().properties
    target = kwargs.get("target", rna["target"].default)
    readers = {}
    for target_id, entry in BAKE_TARGETS.items():
        for f in fields(entry.options):
            readers.setdefault(f.name, []).append(target_id)
    wrong = [name for name in kwargs if name in readers and target not in readers[name]]
    if not wrong:
        return None
    names = ", ".join("--" + command.renames.get(n, n).replace("_", "-") for n in wrong)
    others = sorted({t for n in wrong for t in readers[n]})
    return (f"{names} only {'applies' if len(wrong) == 1 else 'apply'} to --target {' or '.join(others)} "
            f"(this bake's target is {target}{'' if 'target' in kwargs else ', the default'})")


def output_extension(kwargs: dict, command: Command) -> str | None:
    """``bake`` and ``preview``: an ``--output`` whose extension names no image format is
    refused before any file is opened (each file's Blender said so only after opening it: a
    batch of 1,000 files started 1,000 Blenders for one typo, a stranger's pass found)."""
    from pathlib import Path

    from ..blender.files import FORMAT_EXTENSIONS

    path = kwargs.get("filepath", "")
    if not path:
        return None
    suffix = Path(path).suffix.lower()
    if suffix in FORMAT_EXTENSIONS:
        return None
    return (f"--output ends in {suffix or 'no extension'!r}, which names no image format: end it in "
            f"{', '.join(FORMAT_EXTENSIONS)}")


def bake_options(kwargs: dict, command: Command) -> str | None:
    """``bake``: :func:`target_options`, then :func:`output_extension`."""
    return target_options(kwargs, command) or output_extension(kwargs, command)


def export_format(kwargs: dict, command: Command) -> str | None:
    """``export``: an ``--output`` whose extension does not fit ``--format`` is refused before
    any file is opened (the operator would say so only after opening each one)."""
    from pathlib import Path

    from ...operators.export import FILE_FORMATS
    from ..blender.files import extensions

    path = kwargs.get("filepath", "")
    if not path:
        return None
    chosen = kwargs.get("format") or command.operator_function().get_rna_type().properties["format"].default
    suffix = Path(path).suffix.lower()
    if suffix in extensions(FILE_FORMATS[chosen]):
        return None
    fitting = [name for name, file_format in FILE_FORMATS.items() if suffix in extensions(file_format)]
    default = "" if "format" in kwargs else " (the default)"
    advice = f"give --format {' or '.join(fitting)}, or " if fitting else ""
    return (f"--output {path} does not fit --format {chosen}{default}: {advice}end the name in "
            f"{' or '.join(extensions(FILE_FORMATS[chosen]))}")


# The operator's filepath as --output. Missing folders are created by the operators
# themselves, under the same rule as in the UI (docs/batch.md, addon/blender/paths.py).
_OUTPUT = {"renames": {"filepath": "output"}}


# A new subcommand is one more entry here; a command whose operator is not registered is
# left out of the command line rather than failing it.
COMMANDS: dict[str, Command] = {
    command.name: command
    for command in (
        Command(
            "bake", "shading_models.bake", "bake a shading model into colour attributes or image textures",
            check=bake_options, outputs_by_object=True, **_OUTPUT,
        ),
        Command(
            "normals", "shading_models.recompute_normals",
            "recompute face-averaged vertex normals and store them as custom normals", reads_images=False,
        ),
        Command(
            "preview", "shading_models.preview",
            "render the four models (and difference maps) side by side through the scene camera",
            check=output_extension, **_OUTPUT,
        ),
        Command(
            "export", "shading_models.export_image",
            "write an image (a bake, the preview sheet) as EXR, PNG, TIFF or CMYK TIFF",
            uses_objects=False, check=export_format, **_OUTPUT,
        ),
    )
}
