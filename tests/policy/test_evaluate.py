import pytest

from fwbc.data.checkpoint import shipped
from fwbc.policy.evaluate import discover_runs


def test_discover_runs_finds_run_folders_and_shipped_checkpoints(tmp_path):
    folder = shipped("tiny_none").parent  # the shipped checkpoints' folder
    assert {p.name for p in discover_runs(folder)} == {"tiny_none", "tiny_estimated", "tiny_gt"}
    assert discover_runs(shipped("tiny_gt")) == [shipped("tiny_gt")]  # a checkpoint itself
    (tmp_path / "a" / "last").mkdir(parents=True)
    (tmp_path / "not_a_run").mkdir()
    assert [p.name for p in discover_runs(tmp_path)] == ["a"]
    with pytest.raises(FileNotFoundError, match="no pi05_force checkpoints"):
        discover_runs(tmp_path / "not_a_run")
