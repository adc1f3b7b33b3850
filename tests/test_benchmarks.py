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
