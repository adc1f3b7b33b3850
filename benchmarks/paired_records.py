"""Paired differences between closed-loop records: NEW − CONTROL per seed, with bootstrap intervals.

Each record is the `trials.jsonl` of a `fwbc bench success --out DIR` run (or its DIR). A pair is a
control and a new record of one variant run on the same seeds, e.g. two training runs that differ in
one choice; trials are paired by seed, and only the seeds both hold count. Per pair and metric: the two
means, their difference and its 95 % percentile-bootstrap interval (`fwbc.eval.success_bench.bootstrap_ci`);
with several pairs (e.g. one per training seed) also the pooled difference, its interval drawn at two
levels (pairs, then seeds within them), so it carries the spread between training runs too.
Metrics: every stage reached (1/0), fell, and for wiping the cleaned fraction, a marked board, the
peak normal force (0 N where the eraser never touches), touched (peak above 1 N) and the seconds on
the board (all, inside the force window).
Run: python benchmarks/paired_records.py --pair CONTROL NEW [--pair CONTROL2 NEW2 ...] [--variant fi] [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fwbc.data.jsonl import read_jsonl
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.eval.success_bench import bootstrap_ci

TOUCH_N = 1.0  # a peak above this: the eraser touched the board
WIPE_METRICS = {
    "cleaned": lambda t: t["metrics"]["cleaned_fraction"],
    "marked": lambda t: float(t["metrics"]["board_marked"] > 0),
    "peak_n": lambda t: t["metrics"]["max_normal_force_n"],
    "touched": lambda t: float(t["metrics"]["max_normal_force_n"] > TOUCH_N),
    "touch_s": lambda t: t["metrics"]["touch_s"],
    "in_window_s": lambda t: t["metrics"]["in_window_s"],
}


def read_record(path: str | Path, variant: str | None = None) -> dict[int, dict]:
    """{seed: trial} of one record (a trials.jsonl or the folder holding it), one variant and task."""
    p = Path(path)
    p = p / "trials.jsonl" if p.is_dir() else p
    if not p.is_file():
        raise FileNotFoundError(f"{path}: no trials.jsonl (a `fwbc bench success --out` folder or its trials.jsonl)")
    trials = read_jsonl(p)
    if variant is not None:
        trials = [t for t in trials if t["variant"] == variant]
    kinds = {(t["variant"], t["task"]) for t in trials}
    if len(kinds) != 1:
        raise ValueError(f"{p}: expected trials of one variant and task, found {sorted(kinds)} (choose with --variant)")
    return {int(t["seed"]): t for t in trials}


def metrics_of(trial: dict) -> dict[str, float]:
    out = {f"stage{k + 1}": float(bool(s)) for k, s in enumerate(trial["stages"])}
    out["fell"] = float(trial["fell"])
    if trial["task"].startswith("wipe"):
        out.update({name: float(get(trial)) for name, get in WIPE_METRICS.items()})
    return out


def paired(pairs: list[tuple[str, str]], variant: str | None = None) -> dict:
    """Per pair and pooled: mean control, mean new, new − control with its interval, per metric."""
    rows, diffs, labels = [], {}, {}
    for i, (control_path, new_path) in enumerate(pairs):
        control, new = read_record(control_path, variant), read_record(new_path, variant)
        seeds = sorted(set(control) & set(new))
        if not seeds:
            raise ValueError(f"{control_path} and {new_path}: no seed in common")
        tasks = {control[seeds[0]]["task"], new[seeds[0]]["task"]}
        if len(tasks) != 1:
            raise ValueError(f"{control_path} and {new_path}: different tasks {sorted(tasks)}")
        mc = [metrics_of(control[s]) for s in seeds]
        mn = [metrics_of(new[s]) for s in seeds]
        row = {"control": str(control_path), "new": str(new_path), "n_seeds": len(seeds), "metrics": {}}
        for name in mc[0]:
            c = np.array([m[name] for m in mc])
            d = np.array([m[name] for m in mn]) - c
            lo, hi = bootstrap_ci(d)
            row["metrics"][name] = {
                "control_mean": float(c.mean()),
                "new_mean": float(c.mean() + d.mean()),
                "diff": float(d.mean()),
                "ci95": [lo, hi],
            }
            diffs.setdefault(name, []).extend(d)
            labels.setdefault(name, []).extend([i] * len(d))
        rows.append(row)
    pooled = {}
    if len(pairs) > 1:
        for name, d in diffs.items():
            if len(set(labels[name])) < len(pairs):
                continue  # a metric some pair's task does not have
            lo, hi = bootstrap_ci(np.array(d), clusters=np.array(labels[name]))
            pooled[name] = {"diff": float(np.mean(d)), "ci95": [lo, hi], "n_trials": len(d)}
    return {"pairs": rows, "pooled": pooled}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pair", nargs=2, action="append", required=True, metavar=("CONTROL", "NEW"))
    ap.add_argument("--variant", default=None, help="the variant to read where a record holds several")
    add_json_arg(ap, "docs/policy/paired_boardcam_handover2.json")
    a = ap.parse_args()
    figures = paired([tuple(p) for p in a.pair], a.variant)
    for i, row in enumerate(figures["pairs"]):
        print(f"pair {i}: {row['new']} − {row['control']} ({row['n_seeds']} seeds)")
        for name, m in row["metrics"].items():
            lo, hi = m["ci95"]
            means = f"{m['new_mean']:8.3f} − {m['control_mean']:8.3f}"
            print(f"  {name:12s} {means} = {m['diff']:+.3f} [{lo:+.3f}, {hi:+.3f}]")
    for name, m in figures["pooled"].items():
        lo, hi = m["ci95"]
        print(f"pooled {name:12s} {m['diff']:+.3f} [{lo:+.3f}, {hi:+.3f}] ({m['n_trials']} trials)")
    write_figures(a.json, figures)


if __name__ == "__main__":
    main()
