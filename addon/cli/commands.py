"""The subcommand table: which operator each subcommand runs, and how its options differ."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import bpy

from ..bake import BakeOptions, mesh_objects
from ..bake_image import image_groups, output_path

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

    def operator_function(self):
        module, name = self.operator.split(".")
        return getattr(getattr(bpy.ops, module), name)

    def properties(self) -> list | None:
        """The operator's RNA properties, or None when the operator is not registered."""
        try:
            rna = self.operator_function().get_rna_type()
        except (KeyError, AttributeError, RuntimeError):
            return None
        # Hidden properties (a file browser's filter_glob …) are no user options.
        return [
            p for p in rna.properties
            if p.identifier != "rna_type" and p.type not in _SKIPPED_TYPES and not p.is_hidden
        ]


def _default(operator: str, identifier: str):
    """The default of an operator property, for options that were not given."""
    module, name = operator.split(".")
    return getattr(getattr(bpy.ops, module), name).get_rna_type().properties[identifier].default


def _prepare_bake(props: dict, objects: list) -> None:
    """Create the folders of the image files the bake will write.

    The operator refuses to save into a missing folder (right for the UI, where the
    user picks an existing one); on the command line ``--output //bakes/{object}.exr``
    should just work. The paths are computed by the add-on's own ``output_path``, so
    they are the ones the operator writes.
    """
    if props.get("target", _default("shading_models.bake", "target")) != "IMAGE" or not props.get("filepath"):
        return
    options = BakeOptions(
        model=props.get("model", _default("shading_models.bake", "model")),
        name=props.get("name", ""),
        filepath=props["filepath"],
        shared=props.get("shared", False),
    )
    meshes, _ = mesh_objects(objects)
    groups = image_groups(meshes, options)
    for image_name, group in groups:
        path = output_path(options, image_name, [o.name for o in group], len(groups) > 1)
        with contextlib.suppress(OSError):  # the operator then says why it cannot save
            Path(bpy.path.abspath(path)).parent.mkdir(parents=True, exist_ok=True)


def _prepare_file(props: dict, objects: list) -> None:
    """Create the folder of ``--output`` (preview and export write one file)."""
    if props.get("filepath"):
        with contextlib.suppress(OSError):  # the operator then says why it cannot save
            Path(bpy.path.abspath(props["filepath"])).parent.mkdir(parents=True, exist_ok=True)


# The operator's filepath as --output, whose missing folders the command's prepare() creates.
_OUTPUT = {"renames": {"filepath": "output"}, "notes": {"filepath": "On the command line missing folders are created."}}

# A new subcommand is one more entry here; a command whose operator is not registered is
# left out of the command line rather than failing it.
COMMANDS: dict[str, Command] = {
    command.name: command
    for command in (
        Command(
            "bake", "shading_models.bake", "bake a shading model into colour attributes or image textures",
            prepare=_prepare_bake, **_OUTPUT,
        ),
        Command(
            "normals", "shading_models.recompute_normals",
            "recompute face-averaged vertex normals and store them as custom normals",
        ),
        Command(
            "preview", "shading_models.preview",
            "render the four models (and difference maps) side by side through the scene camera",
            prepare=_prepare_file, **_OUTPUT,
        ),
        Command(
            "export", "shading_models.export_image",
            "write an image (a bake, the preview sheet) as EXR, PNG, TIFF or CMYK TIFF",
            prepare=_prepare_file, uses_objects=False, **_OUTPUT,
        ),
    )
}
