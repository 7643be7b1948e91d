"""The figures the docs quote between ``<!-- figure: … -->`` markers are what the add-on gives.

``make docs`` writes them (docs/demo_figures.py, docs/figures.py); this test measures the
ones that do not depend on the machine again and compares them with the pages, so a page
cannot keep a number the add-on no longer gives. (The preview timings are measured by
``make docs`` alone: their marker is checked to hold four of them.)
"""

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "docs"))
import demo_figures  # noqa: E402
import figures  # noqa: E402


@pytest.mark.slow
def test_the_pages_quote_the_figures_the_add_on_gives():
    for (page, name), text in demo_figures.measure().items():
        assert figures.quoted(page, name) == text, f"docs/{page}'s figure '{name}' is stale: run make docs"


def test_the_preview_timings_marker_holds_one_time_per_sample_count():
    quoted = figures.quoted("user-guide.md", "demo-preview-timings")
    counts = [int(c) for c in re.findall(r"[\d.]+ s with (\d+) samples?", quoted)]
    assert counts == list(demo_figures.SAMPLES), quoted


def test_a_figure_is_written_between_its_markers_only(tmp_path, monkeypatch):
    page = tmp_path / "page.md"
    page.write_text("before <!-- figure: x -->old<!-- /figure --> after <!-- figure: y -->keep<!-- /figure -->\n")
    monkeypatch.setattr(figures, "DOCS", tmp_path)
    assert figures.write("page.md", "x", "new 1.5") is True
    assert page.read_text() == "before <!-- figure: x -->new 1.5<!-- /figure --> after <!-- figure: y -->keep<!-- /figure -->\n"
    assert figures.write("page.md", "x", "new 1.5") is False
    with pytest.raises(KeyError):
        figures.write("page.md", "z", "nowhere")
