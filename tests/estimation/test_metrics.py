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


def test_bootstrap_intervals_cover_the_mean_and_widen_with_episode_spread():
    from fwbc.estimation.metrics import bootstrap_intervals

    rng = np.random.default_rng(0)

    def episodes(spread):  # 40 excitation episodes, each with its own mean zero-load force
        return [{"kind": "excite", "free_force": np.full(50, 1.0 + spread * rng.standard_normal())} for _ in range(40)]

    tight, wide = episodes(0.01), episodes(0.5)
    ci_t = bootstrap_intervals([tight], ["excite"] * 40, has_tau=False, resamples=300)["force_mae_zero_load_n"]
    ci_w = bootstrap_intervals([wide], ["excite"] * 40, has_tau=False, resamples=300)["force_mae_zero_load_n"]
    for ci, eps in ((ci_t, tight), (ci_w, wide)):
        mean = np.mean([e["free_force"].mean() for e in eps])
        assert ci[0] < mean < ci[1]
    # the half-width of a mean over 40 episodes: ≈ 1.96 σ/√40
    assert (ci_w[1] - ci_w[0]) / 2 == pytest.approx(1.96 * 0.5 / np.sqrt(40), rel=0.35)
    assert (ci_t[1] - ci_t[0]) < 0.05 * (ci_w[1] - ci_w[0])
