"""Every benchmark script publishes its figures the same way: `--json PATH` through
`fwbc.eval.report` (command, commit, date, machine beside the figures), or per-trial records of
its own (the resumable trial benchmarks)."""

from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
# trial benchmarks: a resumable OUT/trials.jsonl (+ table) instead of one figures file
TRIAL_RECORDS = {
    "closed_loop_shipped.py",
    "faults.py",
    "policy_recipe.py",
    "runtime_equivalence.py",
    "estimator_profiles.py",
}


def test_every_benchmark_writes_its_figures_through_the_one_helper():
    scripts = sorted(p for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))
    assert len(scripts) > 20
    for p in scripts:
        src = p.read_text()
        if p.name in TRIAL_RECORDS:
            assert "json" in src, p.name
            continue
        assert "add_json_arg(" in src and "write_figures(" in src, f"{p.name}: no --json through fwbc.eval.report"
        assert "json.dump(" not in src and ".write_text(json.dumps" not in src, f"{p.name}: writes JSON by hand"


def test_door_grasp_probe_sorts_closes_by_what_the_pads_hold():
    import importlib.util

    spec = importlib.util.spec_from_file_location("door_grasp_probe", BENCHMARKS / "door_grasp_probe.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)

    def rows(finger_after_close_m: float, reopen_at: int | None = None) -> list[dict]:
        out = []
        for i in range(60):  # 20 Hz, 3 s; the command closes at row 10
            closed = 10 <= i and (reopen_at is None or i < reopen_at)
            finger = 0.04 if i < 10 else finger_after_close_m
            out.append(
                {
                    "t_s": i * 0.05,
                    "finger_cmd_m": 0.0 if closed else 0.04,
                    "finger_m": finger,
                    "hand_from_grasp_m": [0.03, 0.0, 0.04],
                }
            )
        return out

    on_air = probe.closes(rows(0.0))
    assert len(on_air) == 1 and on_air[0]["t_s"] == 0.5 and on_air[0]["reopened_after_s"] is None
    assert abs(on_air[0]["hand_from_grasp_cm"] - 5.0) < 1e-9
    assert probe.outcome(2, on_air) == "closed on air"
    held = probe.closes(rows(0.01, reopen_at=40))
    assert abs(held[0]["reopened_after_s"] - 1.5) < 1e-9 and probe.outcome(2, held) == "grasp lost"
    # reopened within the second: the stroke is read before the reopen (open fingers are no grasp)
    flip = probe.closes(rows(0.0, reopen_at=12))
    assert flip[0]["finger_closed_m"] == 0.0 and probe.outcome(2, flip) == "closed on air"
    assert probe.outcome(2, probe.closes(rows(0.04))) == "closed on air"  # stroke 4 cm: never closed
    assert probe.outcome(1, on_air) == "closed on air"  # read from the closes, not the Grasp stage
    assert probe.outcome(3, on_air) == "reached Manipulate" and probe.outcome(0, on_air) == "before Approach"
    assert probe.outcome(2, []) == "no close at the handle"
    far = probe.closes(rows(0.0))
    far[0]["hand_from_grasp_cm"] = 30.0  # a close in mid-air on the way
    assert probe.outcome(1, far) == "no close at the handle"
