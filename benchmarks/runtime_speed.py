"""Closed-loop speed of the one runtime: the tiny FWBC policy (tiny_estimated, compensation on) on
the door task with three cameras, as a multiple of real time, with a per-part breakdown; and the
200 Hz chain without physics (estimator → descriptors/buffers → compensation generator → shaper)
beside bare `mj_step` of the same scene, in the same run.

Targets (issue 12): closed loop ≥ 1.0× real time on one core; the chain median ≤ 250 µs, p99 ≤ 1 ms.
Run on one core: `taskset -c 0 python benchmarks/runtime_speed.py [--json docs/runtime/runtime_speed.json]`
(torch is pinned to 1 thread).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import mujoco
import numpy as np
import torch

from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.episode import rollout, start_task


def bare_mj_step_us(task: str, seconds: float) -> float:
    _, _, sim, _, _ = start_task(task, 0)
    n = int(seconds * sim.control_hz)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(sim.model, sim.data, nstep=sim.cfg.substeps)
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=12.0, help="simulated seconds of the closed-loop episode")
    ap.add_argument("--task", default="door")
    ap.add_argument("--seed", type=int, default=9101)
    ap.add_argument("--policy", default="tiny_estimated")
    add_json_arg(ap, "docs/runtime/runtime_speed.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        mj_us = bare_mj_step_us(a.task, 4.0)
        res = rollout(
            a.policy, a.task, a.seed, tmp, compensation="on", max_seconds=a.seconds, profile=True, latency_ms=None
        )
        mj_us_after = bare_mj_step_us(a.task, 4.0)
    tm = res["timing"]
    n = len(tm["physics"])
    total = sum(v.sum() for v in tm.values())
    print(f"closed loop: {a.policy} on {a.task}, {res['sim_s']:.1f} s simulated, cameras 3 × 64 px at 15 Hz")
    print(f"  real-time factor {res['sim_s'] / res['wall_s']:.2f}× (loop parts only: {res['sim_s'] / total:.2f}×)")
    print(f"  {'part':<13}{'mean µs/tick':>13}{'share':>8}")
    for k, v in tm.items():
        print(f"  {k:<13}{1e6 * v.mean():>13.1f}{v.sum() / total:>8.1%}")
    chain = tm["estimate"] + tm["compensation"]
    print(
        f"200 Hz chain without physics (estimate + compensation), {n} ticks: median {1e6 * np.median(chain):.0f} µs, "
        f"p99 {1e6 * np.percentile(chain, 99):.0f} µs, max {1e6 * chain.max():.0f} µs"
    )
    print(
        f"bare mj_step ({a.task} scene, 5 substeps per tick): {mj_us:.0f} / {mj_us_after:.0f} µs per tick "
        "(before / after the episode)"
    )
    print(
        f"policy: {res['query']['n']} queries, wall median {res['query']['wall_ms_median']} ms, "
        f"p95 {res['query']['wall_ms_p95']} ms"
    )
    figs = {"policy": a.policy, "task": a.task, "sim_s": res["sim_s"], "x_real_time": res["sim_s"] / res["wall_s"]}
    figs["parts_mean_us_per_tick"] = {k: 1e6 * v.mean() for k, v in tm.items()}
    figs["chain_us"] = {
        "median": 1e6 * np.median(chain),
        "p99": 1e6 * np.percentile(chain, 99),
        "max": 1e6 * chain.max(),
    }
    figs |= {"bare_mj_step_us_per_tick_before_after": [mj_us, mj_us_after], "query": res["query"]}
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
