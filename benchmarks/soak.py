"""Soak: the closed loop at 200 Hz for a long simulated time without rendering — the scripted
operator's door episodes back to back with the estimator and the compensation chain in the loop —
loop time per tick p50 / p99 / p99.9 and resident memory sampled every simulated minute (it should
stay flat), no exception. The issue asks for one simulated hour: `--minutes 60` (about 20–30 min on
one core here). `--json docs/runtime/soak.json` keeps the figures."""

from __future__ import annotations

import argparse
import time

import numpy as np

from fwbc.compensation.chain import CompensationChain
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.actors import operator_actor
from fwbc.runtime.episode import start_task
from fwbc.runtime.loop import ControlLoop


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=5.0)
    add_json_arg(ap, "docs/runtime/soak.json")
    a = ap.parse_args()
    chain = CompensationChain.shipped()
    target = int(a.minutes * 60 * 200)
    ticks, episode, rss = 0, 0, []
    tick_s = np.zeros(target)  # preallocated: the harness itself must not grow
    next_sample = 0
    while ticks < target:
        task, op_cls, sim, wbc, s = start_task("door", 70_000 + episode, episode)
        loop = ControlLoop(
            sim,
            wbc,
            operator_actor(op_cls(task, wbc), sim, wbc),
            world=sim,
            task=task,
            estimator=chain.est,
            chain=chain,
            compensation="on",
        )
        loop.reset(s)
        going = True
        while going and loop.k < task.max_seconds * 200 and ticks < target:
            t0 = time.perf_counter()
            going = loop.tick()
            tick_s[ticks] = time.perf_counter() - t0
            ticks += 1
            if ticks >= next_sample:
                rss.append(rss_mib())
                next_sample += 60 * 200
        episode += 1
    t = tick_s[:ticks] * 1e6
    print(f"{ticks} ticks ({ticks / 200 / 60:.1f} simulated min, {episode} door episodes), no exception")
    print(
        f"loop time per tick: p50 {np.percentile(t, 50):.0f} µs, p99 {np.percentile(t, 99):.0f} µs, "
        f"p99.9 {np.percentile(t, 99.9):.0f} µs, max {t.max():.0f} µs"
    )
    print(f"resident memory per simulated minute (MiB): {[round(x) for x in rss]}")
    figs = {"ticks": ticks, "episodes": episode, "exception": None, "rss_mib_per_simulated_minute": rss}
    figs |= {f"loop_us_p{q}": np.percentile(t, q) for q in (50, 99, 99.9)} | {"loop_us_max": t.max()}
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
