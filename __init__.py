"""Shading Models: classic illumination and shading models (flat, Gouraud, Phong, fast Phong)."""

from . import operators
from .addon import cli, handlers, panels, properties

_MODULES = (properties, operators, panels, handlers, cli)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
