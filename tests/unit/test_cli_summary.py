"""The batch summary's table lines up in a terminal whatever the files are called."""

from addon.cli.outcomes import Outcome, columns, print_summary


def test_wide_characters_take_two_columns_and_combining_marks_none():
    assert columns("abc") == 3
    assert columns("日本語") == 6
    assert columns("e\u0301") == 1  # e and a combining acute: one column, two code points


def test_the_status_column_starts_at_one_terminal_column_for_every_file(capsys):
    """A name in 日本語 put its row's status three columns to the right (a stranger's pass)."""
    outcomes = [Outcome("日本語.blend", 0, 1.0, ""), Outcome("abc.blend", 0, 1.0, ""), Outcome("ｆｕｌｌ.blend", 1, 0.5, "x")]
    print_summary("bake", outcomes, saving=False)
    rows = [line for line in capsys.readouterr().out.splitlines() if ".blend" in line]
    assert len(rows) == 3
    starts = {columns(row[: row.index(status)]) for row, status in zip(rows, ("ok", "ok", "FAILED"), strict=True)}
    assert len(starts) == 1, rows
