"""Output paths: ``//`` against the .blend, placeholders that cannot leave their folder,
and the one rule for missing folders.

The rule (UI, Python and command line alike): a missing output folder is created when the
bake writes its file, and the report says so ("created folder …"); the nearest folder
that exists must be writable. A ``//`` path needs the .blend to be saved.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import bpy

from ..errors import BakeError

PLACEHOLDERS = ("{object}", "{model}", "{blend}")
# Separators, parent references and characters file systems refuse, in a name put into a path.
_UNSAFE = re.compile(r'[\\/:*?"<>|\x00-\x1f]')


def safe_part(name: str) -> str:
    """``name`` as one path component: separators and reserved characters become ``_``,
    and a name of dots alone (``.``, ``..``) is prefixed, so it cannot step out of its folder."""
    part = _UNSAFE.sub("_", name).strip() or "_"
    return f"_{part}" if set(part) == {"."} else part


def blend_name() -> str:
    """The .blend's name without its extension ("untitled" when it is not saved)."""
    return Path(bpy.data.filepath).stem if bpy.data.filepath else "untitled"


def absolute(path: str) -> Path:
    """``path`` with ``//`` resolved against the .blend's folder, made absolute."""
    if path.startswith("//") and not bpy.data.filepath:
        raise BakeError(f"{path}: '//' is relative to the .blend file, which is not saved yet: save it first, or give a full path")
    return Path(os.path.abspath(bpy.path.abspath(path)))


def fill(template: str, values: dict[str, str]) -> str:
    """``template`` with each ``{key}`` replaced by its value made safe (:func:`safe_part`);
    the result is checked to lie inside the folder the template names before its first placeholder.
    A ``{word}`` that is no placeholder (``{Object}``, ``{modle}``) is an error, not a file name."""
    unknown = sorted(set(re.findall(r"\{[A-Za-z_]+\}", template)) - set(PLACEHOLDERS))
    if unknown:
        raise BakeError(f"{template}: {', '.join(unknown)} is no placeholder; use {', '.join(PLACEHOLDERS)}")
    path = template
    for key, value in values.items():
        path = path.replace("{" + key + "}", safe_part(value))
    first = min((i for i in (template.find(p) for p in PLACEHOLDERS) if i >= 0), default=-1)
    if first >= 0:
        folder = absolute(os.path.dirname(template[:first]) or ".").resolve()
        if not absolute(path).resolve().is_relative_to(folder):
            raise BakeError(f"{path}: the filled-in path leaves the folder {folder}")
    return path


def missing_folder(path: Path) -> Path | None:
    """The folder that must be created to write ``path`` (None when it exists); raises
    BakeError when it cannot be: the path is a folder, a parent is a file, or the nearest
    existing folder is not writable."""
    if path.is_dir():
        raise BakeError(f"{path} is a folder, not a file")
    folder = path.parent
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise BakeError(f"Cannot save {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK):
        raise BakeError(f"Cannot save {path}: the folder {existing} is not writable")
    return None if existing == folder else folder


def make_folder(path: Path) -> str:
    """Create the folder ``path`` needs; returns a report line, or "" when it existed."""
    folder = missing_folder(path)
    if folder is None:
        return ""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:  # e.g. below /proc, or a full disk: said as the other path errors are
        raise BakeError(f"Cannot save {path}: cannot create the folder {folder} ({error.strerror})") from None
    return f"Created folder {folder}"
