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

    def fake_trial(variant, task, seed):  # the trial itself is tested below on the real sim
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
