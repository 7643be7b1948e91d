"""The commands' options without Blender: the operators' RNA properties as data.

The options of a command come from its operator's RNA properties (``options``), which
only a running Blender has. ``make build`` (tools/build_extension.py) starts Blender once
with the new zip, writes what the parser reads of each property into ``options.json``
(:func:`dump`) and adds it to the zip. ``bin/shading-models --help``, ``COMMAND --help``
and the batch parent then build the same parser from it (:func:`load`) without starting
Blender (3.6 s on a quiet machine, 22 s on a loaded one, for a page of text). A zip built
without it (Blender's own ``extension build``) has none: help then starts Blender.

No bpy at import: :func:`dump` needs Blender, :func:`load` does not.
"""

from __future__ import annotations

import json
import pkgutil
from dataclasses import asdict, dataclass

FILE = "options.json"


@dataclass(frozen=True)
class Item:
    """One choice of an enum property."""

    identifier: str
    name: str
    description: str


@dataclass(frozen=True)
class Property:
    """What ``options`` and ``one_file`` read of an RNA property, under the same names."""

    identifier: str
    name: str
    description: str
    type: str
    subtype: str = "NONE"
    default: object = None
    is_enum_flag: bool = False
    default_flag: tuple[str, ...] = ()
    enum_items: tuple[Item, ...] = ()
    array_length: int = 0
    default_array: tuple = ()
    hard_min: float = 0
    hard_max: float = 0
    is_hidden: bool = False


def of_rna(prop, checked: tuple[float, float] | None = None) -> Property:
    """The snapshot of one RNA property (Blender running); ``checked``: the (low, high) the
    operator accepts, where the property's own hard limits are wider."""
    is_enum = prop.type == "ENUM"
    flag = is_enum and prop.is_enum_flag
    length = getattr(prop, "array_length", 0)
    return Property(
        identifier=prop.identifier, name=prop.name, description=prop.description, type=prop.type,
        subtype=getattr(prop, "subtype", "NONE"),
        default=None if flag or length else getattr(prop, "default", None),
        is_enum_flag=flag,
        default_flag=tuple(sorted(prop.default_flag)) if flag else (),
        enum_items=tuple(Item(i.identifier, i.name, i.description) for i in prop.enum_items) if is_enum else (),
        array_length=length,
        default_array=tuple(prop.default_array) if length else (),
        hard_min=checked[0] if checked else getattr(prop, "hard_min", 0),
        hard_max=checked[1] if checked else getattr(prop, "hard_max", 0),
        is_hidden=prop.is_hidden,
    )


def dump(commands) -> str:
    """Every registered command's properties (``commands``: the table, ``commands.COMMANDS``,
    which reads them), as JSON (Blender running)."""
    data = {}
    for command in commands.values():
        props = command.properties()
        if props is not None:
            data[command.name] = [asdict(p) for p in props]
    return json.dumps(data, indent=1, sort_keys=True)


def _property(data: dict) -> Property:
    data = dict(data)
    data["enum_items"] = tuple(Item(**i) for i in data.get("enum_items", ()))
    for name in ("default_flag", "default_array"):
        data[name] = tuple(data.get(name, ()))
    return Property(**data)


def load() -> dict[str, list[Property]] | None:
    """The snapshot in this package (in the zip), by command; None when there is none."""
    try:
        raw = pkgutil.get_data(__package__, FILE)
    except OSError:
        return None
    if raw is None:
        return None
    try:
        return {name: [_property(p) for p in props] for name, props in json.loads(raw).items()}
    except (ValueError, TypeError, KeyError):
        return None
