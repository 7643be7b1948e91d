"""The repository root as pytest sees it: a folder that holds tests, never imported.

The root's ``__init__.py`` is the extension's (Blender imports the folder as a package).
pytest makes a folder with an ``__init__.py`` a Package and, before the first test in it,
imports that file under the folder's name: in a checkout named ``shading-models`` (not an
identifier) the import fails and every test errors ("attempted relative import with no
known parent package"); in one named ``main`` it imports the add-on, and bpy with it,
into the unit tests, before the integration conftest has set Blender's user folder up.
The root Package's set-up (that import, for setup_module functions the add-on has none
of) is skipped here. This file lies in tests/, which has no ``__init__.py``: a conftest in
the root would itself be imported as ``main.conftest``, running the root ``__init__.py``.
No bpy here.
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def pytest_collection_modifyitems(items):
    roots = {node for item in items for node in item.listchain()
             if isinstance(node, pytest.Package) and Path(node.path).resolve() == ROOT}
    for root in roots:
        root.setup = lambda: None
