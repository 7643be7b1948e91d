"""Entries added to the core's registries for one test (a helper module the tests share):
what a new entry, written as docs/architecture.md describes, gets from the code that
loops over the registry."""

from __future__ import annotations

from addon.shading import specular


def register_specular_model(monkeypatch, model: specular.SpecularModel) -> int:
    """Append ``model`` to the specular registry for the test; returns its index (the
    material table's integer). Every consumer reads the registry through the module."""
    monkeypatch.setattr(specular, "SPECULAR_MODELS", (*specular.SPECULAR_MODELS, model))
    monkeypatch.setattr(specular, "SPECULAR_IDS", (*specular.SPECULAR_IDS, model.id))
    return len(specular.SPECULAR_MODELS) - 1
