"""Shading Models: classic illumination and shading models (flat, Gouraud, Phong, fast Phong)."""

from . import operators
from .addon import cli, handlers, live, panels, properties

_MODULES = (properties, operators, panels, handlers, live, cli)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
