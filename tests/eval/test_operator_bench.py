"""`fwbc bench operator`: records, resumability, the table and its confidence intervals."""

import json

import pytest

from fwbc.eval import operator_bench as ob


def test_seed_specs_and_wilson_interval():
    assert ob.parse_seeds("3-5") == [3, 4, 5] and ob.parse_seeds("7,9") == [7, 9]
    with pytest.raises(ValueError, match="empty"):
        ob.parse_seeds("5-3")
    lo, hi = ob.wilson(45, 50)
    assert lo == pytest.approx(0.786, abs=2e-3) and hi == pytest.approx(0.957, abs=2e-3)
    assert ob.wilson(0, 10)[0] == 0.0 and ob.wilson(10, 10)[1] == 1.0


def test_bench_records_resume_and_table(tmp_path, monkeypatch):
    calls = []

    def fake_trial(variant, task, seed, task_params=()):  # the trial itself is tested below on the real sim
        calls.append((variant, task, seed))
        stage = 5 if variant == "full" else 2
        return {
            "variant": variant,
            "task": task,
            "seed": seed,
            "stage": stage,
            "stages": [stage > k for k in range(5)],
            "success": stage == 5,
            "fell": False,
        }

    monkeypatch.setattr(ob, "run_trial", fake_trial)
    out = tmp_path / "b.json"
    rows = ob.run_bench(["full", "no_force"], ["door"], [1, 2], out, progress=False)
    assert len(rows) == 4 and len(calls) == 4
    ob.run_bench(["full", "no_force"], ["door"], [1, 2, 3], out, progress=False)
    assert len(calls) == 6  # the two finished seeds were not run again
    saved = json.loads(out.read_text())
    assert [r["seed"] for r in saved] == [1, 1, 2, 2, 3, 3]
    md = ob.table(saved)
    assert "| door | full | 3 | 100% (44%–100%) |" in md and "| door | no_force | 3 | 0% (0%–56%) |" in md
    with pytest.raises(ValueError, match="unknown variant"):
        ob.run_bench(["bogus"], ["door"], [1], out, progress=False)


def test_without_the_force_intent_the_door_is_not_opened():
    full, no_force = ob.run_trial("full", "door", 20000), ob.run_trial("no_force", "door", 20000)
    assert full["success"], full
    assert no_force["stage"] <= 3 and not no_force["stages"][3]  # the door is never pushed past 1.1 rad
    assert set(full) >= {"variant", "task", "seed", "stage", "stages", "fell", "metrics"}


def test_sweep_runs_each_value_on_the_same_seeds_and_tabulates(tmp_path, monkeypatch):
    def fake_trial(variant, task, seed, task_params=()):
        (spec,) = task_params
        scale = float(spec.split("=x")[1])
        ok = scale <= 1.0 or seed == 1  # the stiff closer defeats the operator on one seed in two
        return {
            "variant": variant,
            "task": task,
            "seed": seed,
            "stage": 5 if ok else 3,
            "stages": [True] * 3 + [ok] * 2,
            "success": ok,
            "fell": False,
            "task_values": {"closer_k_nm_per_rad": 12.0 * scale},
            "task_params": list(task_params),
        }

    monkeypatch.setattr(ob, "run_trial", fake_trial)
    out = tmp_path / "sweep.json"
    rows = ob.run_sweep("full", "door", "closer_k_nm_per_rad", ["x0.5", "x1", "x2"], [1, 2], out, progress=False)
    assert len(rows) == 6 and {r["seed"] for r in rows} == {1, 2}
    md = out.with_suffix(".md").read_text()
    assert "| x0.5 (mean 6) | 2 | 100% " in md and "| x2 (mean 24) | 2 | 50% " in md
    assert out.with_suffix(".png").stat().st_size > 5_000
    again = ob.run_sweep("full", "door", "closer_k_nm_per_rad", ["x0.5", "x1", "x2"], [1, 2], out, progress=False)
    assert again == rows  # resumed from the log, nothing re-run with other values mixed in
