"""`train_all` + `evaluate` end to end on a few real (short) collected episodes: every method and
ablation row is produced, the split holds episodes out, and the table has the paper's columns."""

import json

import numpy as np
import pytest

from fwbc.cli import main
from fwbc.estimation.pipeline import evaluate, find_episodes, gate_paths, split, train_all, training_split
from fwbc.estimation.replay import GT_SENSOR_LABEL


@pytest.fixture(scope="module")
def est_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("est_data")
    for task, n, seed in (("excite", 3, 1), ("calib", 2, 2), ("touch", 2, 3), ("door", 2, 4)):
        args = ["collect", "--task", task, "--episodes", str(n), "--seed", str(seed), "--no-cameras", "--no-lerobot"]
        assert main([*args, "--out", str(root / task)]) == 0
    return root


def test_split_holds_out_the_last_episodes(est_data):
    found = find_episodes(est_data)
    assert {k: len(v) for k, v in found.items()} == {"excite": 3, "calib": 2, "touch": 2, "door": 2}
    train, test = split(found, heldout=25)
    for kind in found:
        assert len(test[kind]) == 1 and test[kind][0] == found[kind][-1]
        assert not set(map(str, (p for p, _ in test[kind]))) & set(map(str, (p for p, _ in train[kind])))


def test_extra_training_folders_join_the_training_split_only(est_data, tmp_path):
    extra = tmp_path / "more_excite"
    args = ["collect", "--task", "excite", "--episodes", "1", "--seed", "9", "--no-cameras", "--no-lerobot"]
    assert main([*args, "--out", str(extra)]) == 0
    base_train, test = split(find_episodes(est_data), heldout=25)
    train = training_split(est_data, 25, extra_train=[extra])
    (extra_path,) = [p for p, _ in find_episodes(extra)["excite"]]
    assert [p for p, _ in train["excite"]] == [extra_path] + [p for p, _ in base_train["excite"]]
    assert all(train[k] == base_train[k] for k in ("calib", "touch", "door"))
    held_out = {p for eps in test.values() for p, _ in eps}
    assert held_out.isdisjoint(p for eps in train.values() for p, _ in eps)
    # the gate's held-back recordings are training-split excitation / touch recordings
    assert set(gate_paths(train)) <= {p for k in ("excite", "touch") for p, _ in train[k]}


def test_train_all_and_evaluate_produce_the_table(est_data, tmp_path):
    ck = train_all(est_data, tmp_path / "ck", seeds=(0, 1), steps_scale=0.02, progress=False, mask_after_ticks=0)
    assert sorted(p.name for p in (ck / "hsr_force").iterdir()) == ["seed0", "seed1"]
    # the per-profile training mask reaches every HSR-Force seed's config (benchmarks/estimator_profiles.py)
    for s in ("seed0", "seed1"):
        assert json.loads((ck / "hsr_force" / s / "config.json").read_text())["train_mask_after_ticks"] == 0
    res = evaluate(est_data, ck, progress=False, bootstrap=30)
    rows = res["table"]
    assert res["split"] == "validation"
    # every method has a 95 % interval over episodes; with one held-out episode per kind every
    # resample is the same set, so each interval collapses onto the table's (seed-mean) value
    assert set(res["intervals_95"]) == set(rows)
    for name, ci in res["intervals_95"].items():
        key = "tau_mae_all_free_nm" if name != "DF-MLP" else "force_mae_zero_load_n"
        assert ci[key][0] == pytest.approx(rows[name][key][0]) == ci[key][1]
    assert {
        "GMO-SI",
        "NEXT",
        "DF-MLP",
        "HSR-Force (state only)",
        "HSR-Force (history only)",
        "HSR-Force (dual + gate)",
        GT_SENSOR_LABEL,
    } <= set(rows)
    assert res["heldout"] == {"excite": 1, "calib": 1, "touch": 1, "door": 1} and res["seeds"] == [0, 1]
    oracle = rows[GT_SENSOR_LABEL]
    json.dumps(res)  # serialisable as the CLI writes it
    hsr = rows["HSR-Force (dual + gate)"]
    for key in ("force_mae_zero_load_n", "tau_mae_all_free_nm", "touch_auc", "known_load_episode_mae_static_n"):
        assert key in hsr and key in oracle
    mean, sd = oracle["tau_mae_all_free_nm"]  # (mean, s.d. over seeds); one "seed" for the oracle
    assert np.isfinite(mean) and mean < 0.2 and sd is None
    assert hsr["tau_mae_all_free_nm"][1] is not None  # two seeds → an s.d.
    # the known-load columns on other recordings (here every calibration episode, both of them)
    other = evaluate(est_data, ck, known_load_dir=est_data / "calib", progress=False, bootstrap=0)
    assert other["heldout"] == {**res["heldout"], "calib": 2}
    assert other["table"][GT_SENSOR_LABEL]["touch_auc"] == oracle["touch_auc"]
    with pytest.raises(ValueError, match="no calibration recordings"):
        evaluate(est_data, ck, known_load_dir=est_data / "touch", progress=False)
    # a test folder (fresh seeds): all of its episodes are evaluated, none of the validation split
    test = evaluate(est_data, ck, test_dir=est_data / "touch", progress=False, bootstrap=0)
    assert test["split"] == "test" and test["heldout"] == {"excite": 0, "calib": 0, "touch": 2, "door": 0}
