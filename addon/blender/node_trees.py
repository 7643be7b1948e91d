"""Walking node trees: a tree's nodes and those of the node groups it uses."""

from __future__ import annotations

from collections.abc import Iterable, Iterator


def nodes_within(trees: Iterable) -> Iterator:
    """Every node of ``trees`` and of the node groups they use, nested groups included, each
    group once (a group several trees share, or one inside itself, is walked once)."""
    seen: set[int] = set()
    pending = list(trees)
    while pending:
        tree = pending.pop()
        if tree is None or tree.as_pointer() in seen:
            continue
        seen.add(tree.as_pointer())
        for node in tree.nodes:
            yield node
            if node.type == "GROUP":
                pending.append(node.node_tree)
