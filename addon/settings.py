"""The sidebar's settings (``Scene.shading_models``) as bake options: one rule for what its
buttons pass to the operators and what Live bakes with.

The settings hold bake options under the options' own field names (``SCENE_NAMES`` lists
the one that differs), so which settings reach which operator is derived from the
targets' option dataclasses, never listed by hand.
"""

from __future__ import annotations

from dataclasses import fields

SCENE_NAMES = {"name": "attribute_name"}


def option_names(*options: type) -> list[str]:
    """The fields of the option dataclasses ``options``, each once, in order."""
    return list(dict.fromkeys(f.name for cls in options for f in fields(cls)))


def scene_options(settings, names) -> dict:
    """``{option: value}`` of the options among ``names`` that the scene's settings hold."""
    held = settings.bl_rna.properties
    return {n: getattr(settings, SCENE_NAMES.get(n, n)) for n in names if SCENE_NAMES.get(n, n) in held}
