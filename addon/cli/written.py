"""The files a command wrote: those its ``--output`` names, new or replaced while it ran.

A bake's ``--output`` is a pattern: ``{object}`` and ``{model}`` are filled in by the
operator (the object's name is added before the extension when several images are saved
and the pattern has no ``{object}``), ``<UDIM>`` and ``<UVTILE>`` by each tile. A file
counts as this command's when its name fits the pattern filled with *this* file's objects
and model (so ``a.blend`` cannot claim ``a_x.blend``'s ``a_x_Sphere.png`` through
``{blend}_{object}``), and when it is new or another file than before the command ran
(the add-on writes each file beside and renames it over: a new inode). No clock is read,
so a machine whose clock differs from the storage's records its outputs all the same.
"""

from __future__ import annotations

import glob
import os
import re

from ..blender.paths import safe_part

_TOKENS = re.compile(r"(\{object\}|\{model\}|<UDIM>|<UVTILE>)")


def _wildcard(template: str) -> str:
    """A glob over every file the template could name (and the object's name before the extension)."""
    root, ext = os.path.splitext(glob.escape(template))
    return _TOKENS.sub("*", root) + "*" + ext


def _pattern(template: str, names: list[str] | None, model: str | None) -> re.Pattern:
    """The names the template gives for ``names`` (None: a path taken as it is)."""
    if names is None:
        return re.compile(re.escape(template))
    objects = "|".join(re.escape(safe_part(n)) for n in dict.fromkeys([*names, "_".join(names)]))
    fill = {"{object}": f"(?:{objects})", "{model}": re.escape(safe_part(model or "")),
            "<UDIM>": r"\d{4}", "<UVTILE>": r"u\d+_v\d+"}
    root, ext = os.path.splitext(template)
    parts = "".join(fill.get(part, re.escape(part)) for part in _TOKENS.split(root))
    several = "" if "{object}" in template else f"(?:_(?:{objects}))?"  # the object's name added
    tiles = "".join(fill.get(part, re.escape(part)) for part in _TOKENS.split(ext))
    return re.compile(parts + several + tiles)


def _inodes(template: str) -> dict[str, tuple[int, int]]:
    found = {}
    for path in glob.glob(_wildcard(template)) if _TOKENS.search(template) else [template]:
        try:
            status = os.stat(path)
        except OSError:
            continue
        found[path] = (status.st_dev, status.st_ino)
    return found


class Outputs:
    """What ``template`` (absolute) named before the command ran; :meth:`written` after it."""

    def __init__(self, template: str | None, names: list[str] | None, model: str | None):
        self.template = template
        self.names = names
        self.model = model
        self.before = _inodes(template) if template else {}

    def written(self) -> list[str]:
        if not self.template:
            return []
        pattern = _pattern(self.template, self.names, self.model)
        return sorted(path for path, inode in _inodes(self.template).items()
                      if pattern.fullmatch(path) and self.before.get(path) != inode and os.path.isfile(path))
