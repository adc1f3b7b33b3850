"""Each fault × N seeds on door with closer and wiping with the shipped FWBC policy (tiny_estimated,
compensation on), beside the same seeds without the fault: upright %, the largest per-tick step of
the executed base command and of the compensation residual (slew limit 0.0025 / 0.0025 / 0.005 per
tick), max |residual|, stage reached vs no fault, and log completeness (a row for every tick).
Per-trial JSONL in OUT (resumable). The issue asks for 20 seeds per fault and task: `--seeds 20`.
By default a query's latency is its measured wall time, so a rerun of a trial is not bit-identical;
`--latency-ms X` fixes it and makes every trial reproducible (a fall can then be replayed and
compared tick by tick with the same seed without the fault)."""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from fwbc.compensation.shaper import ShaperConfig
from fwbc.data.stream import read_stream
from fwbc.eval.trials import TrialLog
from fwbc.robot.interface import CONTROL_DT_S
from fwbc.runtime.actors import LocalPolicy
from fwbc.runtime.episode import rollout
from fwbc.runtime.faults import FAULTS

SLEW = np.array(ShaperConfig().slew_per_s) * CONTROL_DT_S
SEED0 = 6000


def trial(policy, task, seed, fault, seconds, latency_ms=None):
    with tempfile.TemporaryDirectory() as tmp:
        r = rollout(
            "tiny_estimated",
            task,
            seed,
            tmp,
            compensation="on",
            max_seconds=seconds,
            faults=fault,
            infer=policy,
            latency_ms=latency_ms,
        )
        st = read_stream(r["stream"])
    n_ticks = int(round(r["sim_s"] * 200))
    du = np.abs(np.diff(st["base_cmd_exec"], axis=0)).max(axis=0)
    dr = np.abs(np.diff(st["comp_residual"], axis=0)).max(axis=0)
    return {
        "task": task,
        "seed": seed,
        "fault": fault or "none",
        "upright": not r["fell"],
        "stage": r["stage"],
        "max_cmd_step": du.round(5).tolist(),
        "max_residual_step_over_slew": float((dr / SLEW).max()),
        "max_abs_residual": np.abs(st["comp_residual"]).max(axis=0).round(4).tolist(),
        "finite": bool(np.all(np.isfinite(st["base_cmd_exec"]))),
        "log_complete": len(st["t_s"]) == n_ticks,
        "fault_events": int(sum(1 for e in st["event"] if e)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--tasks", default="door,wipe")
    ap.add_argument("--faults", default=",".join(FAULTS))
    ap.add_argument("--seconds", type=float, default=12.0, help="episode length (the faults fall in 2–6 s)")
    ap.add_argument("--out", default="fwbc_out/faults")
    ap.add_argument("--latency-ms", type=float, default=None, help="fixed query latency (reproducible trials)")
    a = ap.parse_args()
    torch.set_num_threads(1)
    out = Path(a.out)
    log = TrialLog(out / "trials.jsonl", key=lambda r: (r["task"], r["seed"], r["fault"]))
    done = log.done
    policy = LocalPolicy("tiny_estimated")
    for task in a.tasks.split(","):
        for i in range(a.seeds):
            for fault in ["", *a.faults.split(",")]:
                key = (task, SEED0 + i, fault or "none")
                if key in done:
                    continue
                r = trial(policy, task, SEED0 + i, fault, a.seconds, a.latency_ms)
                log.append(r)
                print(json.dumps(r), flush=True)
    rows = [
        "| fault | upright | max Δu per tick (vx, vy, ωz) | max Δr / slew | max abs(r) | stage vs no fault "
        "| log complete |",
        "|---|---|---|---|---|---|---|",
    ]
    for fault in ["none", *a.faults.split(",")]:
        rs = [r for r in done.values() if r["fault"] == fault]
        if not rs:
            continue
        base = {(r["task"], r["seed"]): r["stage"] for r in done.values() if r["fault"] == "none"}
        dstage = [r["stage"] - base[(r["task"], r["seed"])] for r in rs if (r["task"], r["seed"]) in base]
        rows.append(
            f"| {fault} | {np.mean([r['upright'] for r in rs]):.0%} | "
            f"{np.max([r['max_cmd_step'] for r in rs], axis=0).round(3).tolist()} | "
            f"{max(r['max_residual_step_over_slew'] for r in rs):.2f} | "
            f"{np.max([r['max_abs_residual'] for r in rs], axis=0).round(3).tolist()} | "
            f"{np.mean(dstage):+.2f} | {np.mean([r['log_complete'] for r in rs]):.0%} |"
        )
    table = "\n".join(rows) + f"\n\n{a.seeds} seeds × tasks {a.tasks}, {a.seconds:g} s episodes\n"
    (out / "table.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
