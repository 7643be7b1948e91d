"""The command line's modules import one another without a cycle and without another
module's private names (issue 22, item 7: ``farm`` took ``batch``'s ``_message`` and
``_SAVED`` while ``batch`` imported ``farm``). Read from the sources, imports inside
functions included; nothing is imported here."""

import ast
from pathlib import Path

CLI = Path(__file__).resolve().parents[2] / "addon" / "cli"


def _imports() -> dict[str, list[tuple[str, list[str]]]]:
    """Each module's imports of its siblings: (module, names imported from it)."""
    found = {}
    for path in sorted(CLI.glob("*.py")):
        edges = []
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    edges.append((node.module.split(".")[0], [a.name for a in node.names]))
                else:  # from . import stop, manifest
                    edges += [(a.name, []) for a in node.names]
        found[path.stem] = [(m, names) for m, names in edges if (CLI / f"{m}.py").is_file()]
    return found


def test_no_module_takes_another_s_private_names():
    taken = [(module, target, name) for module, edges in _imports().items() for target, names in edges
             for name in names if name.startswith("_")]
    assert taken == []


def test_the_modules_import_one_another_without_a_cycle():
    graph = {module: {target for target, _ in edges} for module, edges in _imports().items()}
    graph.pop("__init__")  # the package imports its parts; none imports the package
    done, path = set(), []

    def visit(module: str) -> None:
        assert module not in path, " → ".join([*path[path.index(module):], module])
        if module in done:
            return
        path.append(module)
        for target in sorted(graph.get(module, ())):
            visit(target)
        path.pop()
        done.add(module)

    for module in sorted(graph):
        visit(module)
    assert {"batch", "farm", "outcomes"} <= set(graph) and "outcomes" in graph["farm"] and "batch" not in graph["farm"]
