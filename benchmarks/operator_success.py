"""Success of the scripted operator (all five stages reached), over N seeds per task, no cameras.

Target (issue 3): ≥ 90 % on each task. Also prints the wipe operator on out-of-domain stains.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.runtime.episode import run_episode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--tasks", default="pick_place,door,door_no_closer,wipe,wipe:ood")
    a = ap.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for spec in a.tasks.split(","):
            task, _, variant = spec.partition(":")
            ok, stages, secs, wall = [], [], [], time.perf_counter()
            for seed in tqdm(range(a.seeds), desc=spec, unit="ep"):
                r = run_episode(task, seed, 10_000 + seed, Path(tmp) / spec, cameras=False, variant=variant)
                ok.append(r.success)
                stages.append(r.stage)
                secs.append(r.seconds)
            results[spec] = (np.mean(ok), np.bincount(stages, minlength=6), np.mean(secs), time.perf_counter() - wall)
            rate, hist, mean_s, wall_s = results[spec]
            print(
                f"RESULT {spec:<16} success {rate:4.0%}  mean episode {mean_s:5.1f} s  wall {wall_s:5.0f} s  "
                f"ending at stage 0..5: {hist.tolist()}",
                flush=True,
            )


if __name__ == "__main__":
    main()
