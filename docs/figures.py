"""Figures the docs quote, kept between markers and written by the script that measures them.

A figure in a page is marked ``<!-- figure: NAME -->the text<!-- /figure -->`` (Markdown
shows only the text). ``make docs`` measures each figure and writes it with :func:`write`;
``tests/integration/test_doc_figures.py`` measures the ones that do not depend on the
machine (scales, counts) again and compares them with :func:`quoted`, so a page cannot
keep a number the add-on no longer gives. Pure Python: no bpy.
"""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parent


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- figure: {re.escape(name)} -->)(.*?)(<!-- /figure -->)", re.S)


def quoted(page: str, name: str) -> str:
    """The text of figure ``name`` in ``docs/page``; KeyError when the page has no such marker."""
    found = _pattern(name).findall((DOCS / page).read_text(encoding="utf-8"))
    if len(found) != 1:
        raise KeyError(f"docs/{page} has {len(found)} markers of the figure '{name}', not one")
    return found[0][1]


def write(page: str, name: str, text: str) -> bool:
    """Put ``text`` between the markers of figure ``name`` in ``docs/page``; True when it changed."""
    quoted(page, name)  # exactly one marker, or KeyError
    path = DOCS / page
    before = path.read_text(encoding="utf-8")
    after = _pattern(name).sub(lambda m: m.group(1) + text + m.group(3), before)
    if after != before:
        path.write_text(after, encoding="utf-8")
    return after != before
