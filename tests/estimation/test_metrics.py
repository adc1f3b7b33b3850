import numpy as np
import pytest

from fwbc.estimation.metrics import aggregate, episode_metrics, markdown_table, roc_auc, summarise_seeds


def test_roc_auc_cases():
    assert roc_auc([0.1, 0.2, 0.8, 0.9], [0, 0, 1, 1])[0] == 1.0
    assert roc_auc([0.9, 0.8, 0.2, 0.1], [0, 0, 1, 1])[0] == 0.0
    assert roc_auc([1.0, 1.0, 1.0, 1.0], [0, 1, 0, 1])[0] == 0.5  # ties: midranks
    auc, dropped = roc_auc([0.1, np.nan, 0.9], [0, 1, 1])
    assert auc == 1.0 and dropped == 1
    assert np.isnan(roc_auc([0.1, 0.2], [1, 1])[0])  # one class: undefined
    rng = np.random.default_rng(0)
    s, y = rng.normal(size=500), rng.integers(0, 2, 500).astype(bool)
    brute = np.mean([(a > b) + 0.5 * (a == b) for a in s[y] for b in s[~y]])
    assert roc_auc(s, y)[0] == pytest.approx(brute)


def _stream(n, contact=None, payload=0.0, speed=1.0):
    st = {
        "arm_dq": np.full((n, 6), speed / np.sqrt(6)),
        "phase": np.array(["free"] * n),
        "payload_kg": np.full(n, payload),
        "gt_contact": np.zeros(n, bool) if contact is None else contact,
        "gt_wrench_ee": np.zeros((n, 6)),
    }
    if payload:
        st["phase"] = np.array(["contact-hold"] * n)
        st["gt_wrench_ee"][:, 2] = -payload * 9.81
    return st


def test_metric_definitions_on_known_inputs():
    n = 400
    ex = episode_metrics("excite", _stream(n), np.full((n, 6), 0.2), np.full(n, 1.5))
    cal = episode_metrics("calib", _stream(n, payload=0.72, speed=0.0), np.zeros((n, 6)), np.full(n, 7.5))
    contact = np.zeros(n, bool)
    contact[100:150] = True
    tau = np.zeros((n, 6))
    tau[100:150] = 1.0
    touch = episode_metrics("touch", _stream(n, contact=contact), tau, np.zeros(n))
    res = aggregate([ex, cal, touch])
    # pooled over the free frames of excitation and touch: 400 frames at 0.2 N·m, and the touch
    # recording's 400 (its phase is "free" throughout), 50 of them at 1.0 N·m
    assert res["tau_mae_all_free_nm"] == pytest.approx((400 * 0.2 + 50 * 1.0) / 800)
    assert res["known_load_frame_mae_static_n"] == pytest.approx(7.5 - 0.72 * 9.81)
    assert res["known_load_episode_mae_static_n"] == pytest.approx(7.5 - 0.72 * 9.81)
    assert res["touch_auc"] == 1.0
    table = markdown_table({"x": summarise_seeds([res, res])})
    assert table.count("|") > 10 and "x" in table
