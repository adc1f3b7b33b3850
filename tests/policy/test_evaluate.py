import pytest
import torch

from fwbc.data.checkpoint import SHIPPED, shipped
from fwbc.policy.evaluate import discover_runs, newest_descriptor_s, presses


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


def test_table_names_each_checkpoints_run():
    from fwbc.policy.evaluate import run_name, table_markdown

    assert run_name("out/estimated/last/pretrained_model") == run_name("out/estimated/last") == "estimated"
    assert run_name("src/fwbc/policy/checkpoints/tiny_gt") == "tiny_gt"
    groups = {"arm": 0.1, "gripper": 0.01, "base": 0.02}
    r = {
        "checkpoint": "a/small_none_base",
        "force_source": "none",
        "fm_loss": 0.25,
        "frames": {"free": 3, "contact": 2},
    }
    table = table_markdown([{**r, "action_mae": {"free": groups, "contact": groups}}])
    assert "| small_none_base | none | 0.2500 |" in table and "3 free, 2 contact" in table


def test_the_newest_descriptor_is_the_last_valid_sample_of_each_frame():
    # histories of 4 samples [s, ds], oldest first; the mask marks the valid ones (padding first)
    v = torch.tensor(
        [
            [[0.0, 0], [1.0, 0], [3.0, 0], [0.5, 0]],
            [[9.0, 0], [2.5, 0], [0.0, 0], [0.0, 0]],
            [[9.0, 0], [9.0, 0], [9.0, 0], [9.0, 0]],
        ]
    )
    m = torch.tensor([[False, True, True, True], [True, True, False, False], [False] * 4])
    batch = {"observation.interaction_gt": v, "observation.interaction_gt_mask": m}
    s = newest_descriptor_s(batch)
    assert s[0] == 0.5 and s[1] == 2.5 and s[2] == -torch.inf  # no valid sample: never pressing
    frames = [{k: x[i] for k, x in batch.items()} for i in range(3)]
    assert [presses(f) for f in frames] == [False, True, False]
