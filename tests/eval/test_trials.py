"""The resumable trial log keeps finished trials, skips a line a kill cut short, refuses a corrupt one."""

import pytest

from fwbc.eval.trials import TrialLog


def test_resume_after_a_cut_line_and_corruption(tmp_path):
    p = tmp_path / "t.jsonl"
    log = TrialLog(p, key=lambda r: (r["a"],))
    log.append({"a": 1, "x": 2.0})
    log.append({"a": 2, "x": 3.0})
    with p.open("a") as f:
        f.write('{"a": 3, "x"')  # killed mid-write
    again = TrialLog(p, key=lambda r: (r["a"],))
    assert (1,) in again and (2,) in again and (3,) not in again
    again.append({"a": 3, "x": 4.0})  # the rerun of the cut trial lands on its own line
    assert set(TrialLog(p, key=lambda r: (r["a"],)).done) == {(1,), (2,), (3,)}
    p.write_text('{"a": 1}\nnot json\n{"a": 2}\n')
    with pytest.raises(ValueError, match="line 2"):
        TrialLog(p, key=lambda r: (r["a"],))
