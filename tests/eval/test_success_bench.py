"""`fwbc bench success`: trials, resumability, settings, intervals, paired differences, tables;
one real closed-loop trial per path (in-process and in worker processes)."""

import json

import numpy as np
import pytest

from fwbc.eval import success_bench as sb


def _fake(stage_of):
    calls = []

    def trial(variant, task, seed, policies, video, max_seconds, task_params, inference):
        calls.append((variant, task, seed, inference))
        stage = stage_of(variant, task, seed)
        return {
            "variant": variant,
            "task": task,
            "seed": seed,
            "stage": stage,
            "stages": [stage > k for k in range(5)],
            "success": stage == 5,
            "fell": False,
        }

    return trial, calls


def test_stain_family_is_one_in_domain_in_three():
    fam = [sb.stain_family(s) for s in range(50000, 50030)]
    assert fam.count("id") == 10 and fam.count("ood") == 20
    assert all(fam[i : i + 3].count("id") == 1 for i in range(0, 30, 3))


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n():
    x = np.r_[np.ones(13), np.zeros(12)]
    lo, hi = sb.bootstrap_ci(x)
    assert lo < x.mean() < hi and 0.3 < lo < 0.4 and 0.6 < hi < 0.75
    lo2, hi2 = sb.bootstrap_ci(np.tile(x, 4))
    assert hi2 - lo2 < 0.6 * (hi - lo)
    assert sb.bootstrap_ci(np.ones(10)) == (1.0, 1.0)


def test_bench_resumes_refuses_other_settings_and_reports(tmp_path):
    # fwbc finishes everything; pi05 stops after Manipulate on the door, at Approach on wiping
    def stage_of(v, t, s):
        if v == "fwbc":
            return 5
        return 3 if t.startswith("door") else 1

    trial, calls = _fake(stage_of)
    out = tmp_path / "bench"
    args = (["pi05", "fwbc"], ["door", "door_no_closer", "wipe"])
    sb.run_bench(*args, [1, 2], out, trial=trial, videos=False, progress=False)
    assert len(calls) == 12
    rows = sb.run_bench(*args, [1, 2, 3], out, trial=trial, videos=False, progress=False)
    assert len(calls) == 18 and len(rows) == 18  # the finished trials were not run again
    with pytest.raises(ValueError, match="not"):
        sb.run_bench(*args, [1], out, trial=trial, videos=False, progress=False, max_seconds=5.0)
    # execution settings reach every trial, are kept in bench.json, and another value is refused
    det = {"noise_scale": 0.0, "n_action_steps": 4, "temporal_ensemble": 0.01, "latency_ms": 40.0}
    sb.run_bench(["pi05"], ["door"], [1], tmp_path / "det", trial=trial, videos=False, progress=False, inference=det)
    assert calls[-1][3] == det
    assert json.loads((tmp_path / "det" / "bench.json").read_text())["inference"] == det
    with pytest.raises(ValueError, match="not"):
        sb.run_bench(["pi05"], ["door"], [2], tmp_path / "det", trial=trial, videos=False, progress=False)
    with pytest.raises(ValueError, match="unknown inference settings"):
        sb.run_bench(["pi05"], ["door"], [1], tmp_path / "x", trial=trial, progress=False, inference={"temp": 1})

    rep = json.loads((out / "summary.json").read_text())
    door = rep["cells"]["pi05/door"]
    assert door["n"] == 3 and door["stage_rate"] == [1.0, 1.0, 1.0, 0.0, 0.0]
    comp = rep["components"]
    assert comp["fwbc"]["average"]["rate"] == 1.0
    assert comp["pi05"]["handle press"]["rate"] == 1.0 and comp["pi05"]["push w/ closer"]["rate"] == 0.0
    assert comp["pi05"]["board cleaned"]["rate"] == 0.0 and comp["pi05"]["average"]["rate"] == 0.25
    pair = next(p for p in rep["paired"] if p["task"] == "wipe")
    assert (pair["a"], pair["b"], pair["n"], pair["diff"]) == ("pi05", "fwbc", 3, -1.0)
    md = (out / "table.md").read_text()
    assert "S3 Manipulate" in md and "S3 Wiping" in md and "| pi05 | fwbc | door | 3 | -100 [-100, -100] |" in md
    tex = (out / "table.tex").read_text()
    assert tex.count(r"\\") >= 7 and r"fwbc\_gt" not in tex and "pi05" in tex
    assert (out / "funnel.png").stat().st_size > 10_000


def test_training_run_replicates_are_assigned_by_seed_and_widen_the_intervals(tmp_path):
    # two training runs of `estimated`: blocks of three seeds alternate; run 0 always crosses, run 1 never
    assert sb.replicate_for_seed(["A", "B", "C"], 7) == ("C", 2) and sb.replicate_for_seed("A", 7) == ("A", 0)
    for r in range(3):  # every run gets wiping's 1 : 2 stain mix
        fams = [sb.stain_family(s) for s in range(50000, 50036) if sb.replicate_for_seed(["A", "B", "C"], s)[1] == r]
        assert fams.count("ood") == 2 * fams.count("id") > 0
    with pytest.raises(ValueError, match="at least one"):
        sb.replicate_for_seed([], 1)
    seen = []

    def trial(variant, task, seed, policies, video, max_seconds, task_params, inference):
        ckpt, r = sb.replicate_for_seed(policies[sb.VARIANTS[variant]["force"]], seed)
        seen.append((seed, ckpt))
        stage = 5 if ckpt == "A" else 1
        return {"variant": variant, "task": task, "seed": seed, "policy": ckpt, "replicate": r, "stage": stage,
                "stages": [stage > k for k in range(5)], "success": stage == 5, "fell": False}  # fmt: skip

    out = tmp_path / "reps"
    seeds = list(range(36))
    sb.run_bench(["fwbc"], ["door"], seeds, out, policies={"estimated": ["A", "B"]}, trial=trial, videos=False,
                 progress=False)  # fmt: skip
    assert [c for s, c in sorted(seen)][:12] == ["A"] * 3 + ["B"] * 3 + ["A"] * 3 + ["B"] * 3
    cell = json.loads((out / "summary.json").read_text())["cells"]["fwbc/door"]
    assert cell["runs"] == 2 and cell["stage_rate"][-1] == 0.5
    lo, hi = cell["stage_ci"][-1]
    plain = sb.bootstrap_ci(np.r_[np.ones(18), np.zeros(18)])
    assert lo < plain[0] and hi > plain[1]  # the spread between the two runs widens the interval
    assert (lo, hi) == (0.0, 1.0)  # two runs that disagree completely: the recipe could be either
    assert cell["by_run"] == [{"run": 0, "n": 18, "successes": 18}, {"run": 1, "n": 18, "successes": 0}]
    table = (out / "table.md").read_text()
    assert "| fwbc | 36 (2 runs) |" in table and "| fwbc | 18 / 18 | 0 / 18 |" in table
    # three runs, seeds that reach only runs 0 and 2: the per-run table keeps run 2 in its own column
    gap = sb.run_bench(["fwbc"], ["door"], [0, 1, 6, 7], tmp_path / "gap", policies={"estimated": ["A", "B", "C"]},
                       trial=trial, videos=False, progress=False)  # fmt: skip
    assert sorted({r["replicate"] for r in gap}) == [0, 2]
    assert "| fwbc | 2 / 2 | – | 0 / 2 |" in (tmp_path / "gap" / "table.md").read_text()
    # within a single cluster the two-level bootstrap is the plain one
    x = np.r_[np.ones(13), np.zeros(12)]
    assert sb.bootstrap_ci(x, clusters=np.zeros(25)) == sb.bootstrap_ci(x)


def test_paired_differences_use_only_common_seeds(tmp_path):
    trial, _ = _fake(lambda v, t, s: 5 if (v == "fwbc" or s == 1) else 0)
    out = tmp_path / "b"
    sb.run_bench(["pi05"], ["door"], [1, 2], out, trial=trial, videos=False, progress=False)
    rows = json.loads((out / "results.json").read_text())
    rows += sb.run_bench(["fwbc"], ["door"], [2, 3], tmp_path / "c", trial=trial, videos=False, progress=False)
    rep = sb.summarise(rows, ["pi05", "fwbc"], ["door"])
    (p,) = rep["paired"]
    assert p["n"] == 1 and p["diff"] == -1.0  # seed 2 only: pi05 0, fwbc 1


def test_unknown_variant_or_task_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown variant"):
        sb.run_bench(["pi0"], ["door"], [1], tmp_path)
    with pytest.raises(ValueError, match="unknown task"):
        sb.run_bench(["pi05"], ["pick"], [1], tmp_path)


def test_real_trials_in_process_and_in_workers_agree(tmp_path):
    """A short real rollout (1.5 s of sim: the approach) through the shipped policy, once in
    process and once in two worker processes: the same seed gives the same record."""
    rec = sb.run_trial("pi05_hold", "door", 7, max_seconds=1.5)
    assert rec["policy"] == sb.POLICIES["none"] and rec["seconds"] == pytest.approx(1.5, abs=0.01)
    assert rec["stages"] == [False] * 5 and rec["query"]["n"] >= 2
    assert rec["policy_step"] is None  # a shipped checkpoint carries no training state
    rows = sb.run_bench(
        ["pi05_hold", "fwbc"], ["door"], [7], tmp_path, workers=2, max_seconds=1.5, videos=False, progress=False
    )
    hold = next(r for r in rows if r["variant"] == "pi05_hold")
    assert {k: hold[k] for k in ("stage", "seconds", "stage_times_s")} == {
        k: rec[k] for k in ("stage", "seconds", "stage_times_s")
    }
    assert hold["metrics"].keys() == rec["metrics"].keys()
    for k, v in rec["metrics"].items():  # torch's thread count may move the last bits of an action
        assert hold["metrics"][k] == (pytest.approx(v, abs=1e-3) if isinstance(v, float) else v)
    # a fixed latency replaces the measured wall time of every query (the trial no longer depends on load)
    fixed = sb.run_trial("pi05_hold", "door", 7, max_seconds=1.5, inference={"latency_ms": 40.0})
    assert fixed["query"]["latency_ms_median"] == fixed["query"]["latency_ms_max"] == 40.0


def test_estimate_quality_sweep_tables_and_plots_the_points(tmp_path):
    # a fake world where success falls with the noise multiple and the delay
    def stage_of(variant, task, seed):
        k, delay_s = sb.QUALITY_VARIANTS[variant]["degraded"]
        return 5 if seed % 8 >= k * 2 + delay_s * 40 else 2

    trial, _ = _fake(stage_of)
    variants = list(sb.QUALITY_VARIANTS)
    rows = sb.run_bench(variants, ["door"], list(range(8)), tmp_path, trial=trial, videos=False, progress=False)
    pts = sb.quality_points(rows, "door")
    assert [p[0] for p in pts["noise"]] == [0.0, 0.5, 1.0, 2.0, 4.0]
    assert [p[0] for p in pts["delay"]] == [0.0, 25.0, 50.0, 100.0]  # delay 0 is the ×0 noise point
    assert [p[1] for p in pts["noise"]] == [1.0, 7 / 8, 6 / 8, 4 / 8, 0.0]
    assert [p[1] for p in pts["delay"]] == [1.0, 7 / 8, 6 / 8, 4 / 8]
    assert (tmp_path / "estimate_quality.png").stat().st_size > 0
    assert "| door | delay | 50 ms | 8 | 75 [" in (tmp_path / "estimate_quality.md").read_text()


def test_quality_variants_put_the_degraded_ground_truth_in_place_of_hsr_force(monkeypatch):
    import fwbc.runtime.episode as episode
    from fwbc.estimation.degraded import DegradedGroundTruth

    seen = {}

    def fake_rollout(policy, task, seed, out, **kw):
        seen.update(kw, policy=policy)
        return {
            "stage": 1,
            "fell": False,
            "sim_s": 1.0,
            "wall_s": 1.0,
            "stage_times_s": [0.5],
            "metrics": {},
            "task_values": {},
            "query": {},
        }

    monkeypatch.setattr(episode, "rollout", fake_rollout)
    sb.run_trial("fwbc_delay_50ms", "door", 7)
    est = seen["estimator_factory"](object())
    assert isinstance(est, DegradedGroundTruth) and est.delay_ticks == 10 and est.noise_scale == 0
    assert seen["compensation"] == "on" and seen["policy"] == sb.POLICIES["estimated"]  # both pathways: fwbc's
    sb.run_trial("fwbc_noise_x2", "door", 7)
    est = seen["estimator_factory"](object())
    assert est.noise_scale == 2.0 and est.delay_ticks == 0 and est.seed == 7
    sb.run_trial("fwbc", "door", 7)
    assert seen["estimator_factory"] is None  # the real variants keep HSR-Force
