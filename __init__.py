"""Shading Models: classic illumination and shading models (flat, Gouraud, Phong, fast Phong)."""

from . import operators
from .addon import cli, handlers, live, panels, properties

# Blender's glTF exporter calls the hooks of an enabled add-on's glTF2ExportUserExtension:
# it clamps the bake's float vertex colours to glTF's 0–1 (addon/blender/gltf.py).
from .addon.blender.gltf import glTF2ExportUserExtension as glTF2ExportUserExtension

_MODULES = (properties, operators, panels, handlers, live, cli)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
