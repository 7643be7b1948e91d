"""Options from RNA: one command-line option per operator property, typed and documented by it.

Enums become choices (case-insensitive), booleans ``--flag``/``--no-flag``, numbers typed
arguments checked against the property's hard range, strings plain arguments.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from .commands import Command

# String subtypes that hold paths: {blend} is filled in for them.
PATH_SUBTYPES = {"FILE_PATH", "DIR_PATH", "FILE_NAME"}
# Option destinations of operator properties carry this prefix, so that a property
# called e.g. "save" or "objects" cannot overwrite the command's own options.
PROP_DEST = "prop_"


def _help_text(text: str) -> str:
    return text.replace("%", "%%")  # argparse %-formats help strings


def _enum_converter(identifiers: list[str]) -> Callable[[str], str]:
    """Case-insensitive enum names; '-' stands for '_' (``fast-phong``)."""
    by_key = {i.upper(): i for i in identifiers}

    def convert(text: str) -> str:
        return by_key.get(text.strip().upper().replace("-", "_"), text)

    return convert


def ranged(kind: type, low, high) -> Callable[[str], int | float]:
    """``int``/``float`` that argparse rejects outside the property's hard range (Blender would clamp silently)."""

    def convert(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a{'n integer' if kind is int else ' number'}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value:g} is outside the range: {_range(low, high, kind is float)}")
        return value

    convert.__name__ = kind.__name__
    return convert


def _boolean(text: str) -> bool:
    """Elements of boolean arrays (single booleans use --flag/--no-flag)."""
    value = text.strip().lower()
    if value in ("1", "true", "on", "yes"):
        return True
    if value in ("0", "false", "off", "no"):
        return False
    raise argparse.ArgumentTypeError(f"{text!r} is not on/off")


def _default_text(prop) -> str:
    if prop.type == "ENUM":
        if prop.is_enum_flag:  # in the items' order; an empty set reads "none"
            value = " ".join(i.identifier for i in prop.enum_items if i.identifier in prop.default_flag) or "none"
        else:
            value = prop.default
    elif getattr(prop, "array_length", 0):
        value = " ".join(str(v) for v in prop.default_array)
    elif prop.type == "BOOLEAN":
        value = "on" if prop.default else "off"
    elif prop.type == "FLOAT":
        value = f"{prop.default:.6g}"  # RNA keeps float32: 1/255 reads 0.00392157, not 0.003921568859368563
    else:
        value = prop.default if prop.default != "" else '""'
    return f"(default: {value})"


def _range(low, high, is_float: bool) -> str:
    """``64–16384``, ``0 or more``, ``any number``: a hard range as people write it."""
    show = (lambda v: f"{v:g}") if is_float else str
    unbounded = 1e9  # RNA's "no limit" is INT_MAX or FLT_MAX
    if abs(high) >= unbounded and abs(low) >= unbounded:
        return "any number"
    if abs(high) >= unbounded:
        return f"{show(low)} or more"
    if abs(low) >= unbounded:
        return f"{show(high)} or less"
    return f"{show(low)}–{show(high)}"


def _range_text(prop) -> str:
    """``Range: 64–16384.``, ``Range: 0 or more.``: the values the option takes (its hard range)."""
    text = _range(prop.hard_min, prop.hard_max, prop.type == "FLOAT")
    return "Any number." if text == "any number" else f"Range: {text}."


def _option_help(prop, renamed: bool, note: str = "") -> str:
    parts = [prop.description.rstrip(".") + "." if prop.description else prop.name + "."]
    if prop.type == "ENUM":
        parts.append("; ".join(f"{item.identifier}: {item.description or item.name}" for item in prop.enum_items) + ".")
    if prop.type == "STRING" and prop.subtype in PATH_SUBTYPES:
        parts.append("{blend} is the .blend file's name without its extension.")
    if prop.type in ("INT", "FLOAT") and not getattr(prop, "array_length", 0):
        parts.append(_range_text(prop))
    if note:
        parts.append(note)
    if renamed:
        parts.append(f"(the operator's '{prop.identifier}')")
    parts.append(_default_text(prop))
    return _help_text(" ".join(parts))


def _argument_kwargs(prop, metavar: str) -> dict:
    """argparse keyword arguments for one operator property."""
    kwargs: dict = {"default": argparse.SUPPRESS}  # only given options reach the operator
    length = getattr(prop, "array_length", 0)
    if prop.type == "ENUM":
        identifiers = [item.identifier for item in prop.enum_items]
        kwargs.update(type=_enum_converter(identifiers), choices=identifiers)
        if prop.is_enum_flag:
            kwargs["nargs"] = "*"
    elif prop.type == "BOOLEAN" and not length:
        kwargs["action"] = argparse.BooleanOptionalAction
    elif prop.type == "BOOLEAN":
        kwargs["type"] = _boolean
    elif prop.type == "INT":
        kwargs["type"] = ranged(int, prop.hard_min, prop.hard_max)
    elif prop.type == "FLOAT":
        kwargs["type"] = ranged(float, prop.hard_min, prop.hard_max)
    else:
        kwargs["type"] = str
    if length:
        kwargs["nargs"] = length
    if "action" not in kwargs and "choices" not in kwargs:
        kwargs["metavar"] = metavar
    return kwargs


def add_operator_options(parser: argparse.ArgumentParser, command: Command, props: list) -> None:
    """One option per operator property: ``--normal-source``, ``--float-image``/``--no-float-image`` …"""
    taken = {"objects", "scene", "save", "quiet", "help", "verbose", "allow_downgrade"}
    group = parser.add_argument_group(f"options of bpy.ops.{command.operator}")
    for prop in props:
        option = command.renames.get(prop.identifier, prop.identifier)
        if option in taken:  # a programming error: fix it with a rename in COMMANDS
            raise ValueError(f"{command.operator}: property '{prop.identifier}' clashes with --{option}")
        taken.add(option)
        metavar = "FILE" if getattr(prop, "subtype", "") in PATH_SUBTYPES else option.upper()
        group.add_argument(
            "--" + option.replace("_", "-"),
            dest=PROP_DEST + prop.identifier,
            help=_option_help(prop, option != prop.identifier, command.notes.get(prop.identifier, "")),
            **_argument_kwargs(prop, metavar),
        )
