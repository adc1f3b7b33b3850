"""`fwbc bench operator`: the scripted operator's rows of the stage-success table (docs/tasks.md).

Each variant removes one ingredient from the demonstrator, with no learning involved, so the rows
show what the tasks need before any policy is trained (and are the upper bounds a learned policy is
compared to):

- full: force intent in the action + the demonstrator's body support (how the dataset is collected);
- no_force: the force intent (and the feel that regulates it) dropped from the action;
- no_support: u_nom straight to the WBC, no body support, no compensation;
- bc: as no_support but with the shipped compensation chain fed by live HSR-Force estimates;
- hold: as no_support but with the WBC's odometry velocity hold (a non-force baseline).

One record per trial (variant, task, seed, stage reached, per-stage flags, fell, seconds, metrics),
appended to a resumable JSONL log as it finishes; the JSON output holds them all.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.control.wbc import WBCConfig
from fwbc.eval.trials import TrialLog, check_names
from fwbc.sim.tasks.base import N_STAGES

VARIANTS: dict[str, dict] = {
    "full": {"force": True, "compensation": "support"},
    "no_force": {"force": False, "compensation": "support"},
    "no_support": {"force": True, "compensation": "off"},
    "bc": {"force": True, "compensation": "on"},
    "hold": {"force": True, "compensation": "off", "wbc_config": WBCConfig(odometry_hold_ki_per_s=4.0)},
}
# bench task name → (runtime task, variant)
BENCH_TASKS: dict[str, tuple[str, str]] = {
    "door": ("door", ""),
    "door_no_closer": ("door_no_closer", ""),
    "wipe": ("wipe", "id"),
    "wipe_ood": ("wipe", "ood"),
    "pick_place": ("pick_place", ""),
}


def parse_seeds(spec: str) -> list[int]:
    """'A-B' (inclusive) or 'a,b,c'."""
    spec = spec.strip()
    if "-" in spec and "," not in spec:
        a, b = (int(x) for x in spec.split("-", 1))
        if b < a:
            raise ValueError(f"--seeds {spec}: the range is empty")
        return list(range(a, b + 1))
    return [int(x) for x in spec.split(",") if x]


def run_trial(variant: str, task: str, seed: int, task_params: tuple[str, ...] = ()) -> dict:
    from fwbc.runtime.episode import run_episode

    check_names("variant", [variant], VARIANTS)
    check_names("bench task", [task], BENCH_TASKS)
    name, task_variant = BENCH_TASKS[task]
    with tempfile.TemporaryDirectory() as tmp:
        r = run_episode(
            name,
            0,
            seed,
            Path(tmp),
            cameras=False,
            variant=task_variant,
            log=False,
            task_params=tuple(task_params),
            **VARIANTS[variant],
        )
    return {
        "variant": variant,
        "task": task,
        "seed": seed,
        "stage": r.stage,
        "stages": [r.stage > k for k in range(N_STAGES)],
        "success": r.stage == N_STAGES,
        "fell": r.fell,
        "seconds": r.seconds,
        "stage_times_s": r.stage_times_s,
        "metrics": r.metrics,
        "task_values": r.task_values,
        "task_params": list(task_params),
    }


def _key(r: dict) -> tuple:
    return (r["variant"], r["task"], r["seed"], tuple(r.get("task_params", ())))


def run_bench(
    variants: list[str],
    tasks: list[str],
    seeds: list[int],
    json_out: str | os.PathLike,
    progress: bool = True,
    task_params: tuple[str, ...] = (),
) -> list[dict]:
    """All trials, seed-major (every variant sees the same seeds first), resumable from
    `<json_out>.jsonl`; writes the JSON list of records to `json_out`."""
    check_names("variant", variants, VARIANTS)
    check_names("bench task", tasks, BENCH_TASKS)
    tp = tuple(task_params)
    out = Path(json_out)
    log = TrialLog(out.with_name(out.name + ".jsonl"), key=_key)
    todo = [(v, t, s) for s in seeds for t in tasks for v in variants if (v, t, s, tp) not in log]
    for v, t, s in tqdm(todo, desc="bench operator", unit="trial", disable=not progress):
        log.append(run_trial(v, t, s, tp))
    rows = [log.done[(v, t, s, tp)] for s in seeds for t in tasks for v in variants]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))
    return rows


def run_sweep(
    variant: str,
    task: str,
    param: str,
    values: list[str],
    seeds: list[int],
    json_out: str | os.PathLike,
    progress: bool = True,
    task_params: tuple[str, ...] = (),
) -> list[dict]:
    """The operator variant on `task` at each value of one task parameter (`NAME=VALUE` or
    `NAME=xK` per value), the same seeds at every value; `task_params` hold at every value (e.g.
    `sim.profile=hard`); resumable like `run_bench`. Writes the
    records, a Markdown table (`<json_out>.md`) and a plot of success against the value (`.png`)."""
    if not values:
        raise ValueError("no values to sweep")
    out = Path(json_out)
    rows = []
    for val in tqdm(values, desc=f"sweep {param}", unit="value", disable=not progress):
        rows += run_bench([variant], [task], seeds, out, progress=False, task_params=(f"{param}={val}", *task_params))
    out.write_text(json.dumps(rows, indent=1))
    lines = [
        f"| {param} | n | success (95 % CI) | mean stage | fell |",
        "|---|---|---|---|---|",
    ]
    xs, ys, los, his = [], [], [], []
    for val in values:
        rs = [r for r in rows if f"{param}={val}" in r["task_params"]]
        k, n = sum(r["success"] for r in rs), len(rs)
        lo, hi = wilson(k, n)
        drawn = [r["task_values"].get(param) for r in rs if r.get("task_values")]
        label = f"{val} (mean {np.mean(drawn):.3g})" if drawn else val
        lines.append(
            f"| {label} | {n} | {k / n:.0%} ({lo:.0%}–{hi:.0%}) | {np.mean([r['stage'] for r in rs]):.2f} | "
            f"{sum(r['fell'] for r in rs)} |"
        )
        xs.append(np.mean(drawn) if drawn else float(val.lstrip("x×")))
        ys.append(k / n)
        los.append(lo)
        his.append(hi)
    table_md = "\n".join(lines) + "\n"
    out.with_suffix(".md").write_text(table_md)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    y = 100 * np.array(ys)
    ax.errorbar(xs, y, yerr=[y - 100 * np.array(los), 100 * np.array(his) - y], marker="o", capsize=3)
    ax.set_xlabel(f"{param} (mean over the seeds)")
    ax.set_ylabel(f"{variant} success on {task} (%)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out.with_suffix(".png"), dpi=120)
    plt.close(fig)
    return rows


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate k/n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def table(rows: list[dict]) -> str:
    """Markdown: final-stage success (95 % CI) and per-stage rates per variant × task."""
    keys = sorted({(r["task"], r["variant"]) for r in rows}, key=lambda x: (x[0], list(VARIANTS).index(x[1])))
    lines = [
        "| task | variant | n | success (95 % CI) | stage 1 | 2 | 3 | 4 | 5 | fell |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for task, variant in keys:
        rs = [r for r in rows if r["task"] == task and r["variant"] == variant]
        n = len(rs)
        k = sum(r["success"] for r in rs)
        lo, hi = wilson(k, n)
        per = np.mean([r["stages"] for r in rs], axis=0)
        fell = sum(r["fell"] for r in rs)
        lines.append(
            f"| {task} | {variant} | {n} | {k / n:.0%} ({lo:.0%}–{hi:.0%}) | "
            + " | ".join(f"{p:.0%}" for p in per)
            + f" | {fell} |"
        )
    return "\n".join(lines)
