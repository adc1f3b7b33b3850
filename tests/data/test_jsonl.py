"""The one JSON-lines reader: rows back in order, a missing file is empty, a broken line is refused
with its file and line, and only with `repair` is a cut last line dropped (from the file too)."""

import pytest

from fwbc.data.jsonl import append_jsonl, read_jsonl


def test_rows_round_trip_and_a_missing_file_is_empty(tmp_path):
    p = tmp_path / "rows.jsonl"
    assert read_jsonl(p) == []
    append_jsonl(p, {"a": 1})
    append_jsonl(p, {"a": 2, "b": [1.5]})
    p.write_text(p.read_text() + "\n")  # a blank line is skipped
    assert read_jsonl(p) == [{"a": 1}, {"a": 2, "b": [1.5]}]


def test_a_cut_last_line_is_refused_unless_repaired(tmp_path):
    p = tmp_path / "rows.jsonl"
    append_jsonl(p, {"a": 1})
    with p.open("a") as f:
        f.write('{"a": 2, "b"')  # a kill mid-write
    with pytest.raises(ValueError, match=r"rows.jsonl: line 2 .*truncated"):
        read_jsonl(p)
    assert read_jsonl(p, repair=True) == [{"a": 1}]
    assert p.read_text() == '{"a": 1}\n'  # the cut line is gone, so the next append starts clean
    append_jsonl(p, {"a": 3})
    assert read_jsonl(p) == [{"a": 1}, {"a": 3}]


def test_a_broken_middle_line_is_refused_even_with_repair(tmp_path):
    p = tmp_path / "rows.jsonl"
    p.write_text('{"a": 1}\nnot json\n{"a": 2}\n')

    class MyError(ValueError):
        pass

    with pytest.raises(MyError, match="line 2"):
        read_jsonl(p, repair=True, error=MyError)
    assert p.read_text() == '{"a": 1}\nnot json\n{"a": 2}\n'  # nothing lost
