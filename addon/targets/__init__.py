"""Where a bake goes. Each target is one module with a :data:`TARGET` (see ``base.py``):
``attribute`` (colour attributes), ``image`` (image textures), ``preview`` (the sheet).
:data:`BAKE_TARGETS` are those the bake operator offers; its enum is derived from them.
"""

from . import attribute, image, preview
from .base import Target, run

BAKE_TARGETS: dict[str, Target] = {t.id: t for t in (attribute.TARGET, image.TARGET)}

__all__ = ["BAKE_TARGETS", "Target", "attribute", "image", "preview", "run"]
