import pytest

from fwbc.data.checkpoint import SHIPPED, shipped
from fwbc.policy.evaluate import discover_runs


def test_discover_runs_finds_run_folders_and_shipped_checkpoints(tmp_path):
    folder = shipped("tiny_none").parent  # the shipped checkpoints' folder
    found = {p.name for p in discover_runs(folder)}
    assert {"tiny_none", "tiny_estimated", "tiny_gt"} <= found
    assert found == {name for name, path in SHIPPED.items() if path.parent == folder}
    assert discover_runs(shipped("tiny_gt")) == [shipped("tiny_gt")]  # a checkpoint itself
    (tmp_path / "a" / "last").mkdir(parents=True)
    (tmp_path / "not_a_run").mkdir()
    assert [p.name for p in discover_runs(tmp_path)] == ["a"]
    with pytest.raises(FileNotFoundError, match="no pi05_force checkpoints"):
        discover_runs(tmp_path / "not_a_run")
