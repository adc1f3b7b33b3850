"""The first closed-loop figures: each shipped tiny policy drives each task on held-out seeds
(never used for training), through the one runtime; stage reached per trial.

Variants (the policy's force source decides the compensation input):
  tiny_none        π0.5, no force tokens, compensation off
  tiny_estimated   force tokens from HSR-Force + compensation from HSR-Force (FWBC)
  tiny_gt          ground-truth force tokens + compensation from the true load (FWBC-GT)
Per-trial results go to OUT/trials.jsonl (a killed run resumes where it stopped); the table is
printed and written to OUT/table.md.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from fwbc.eval.trials import TrialLog
from fwbc.runtime.episode import rollout

VARIANTS = {"tiny_none": "off", "tiny_estimated": "on", "tiny_gt": "gt"}
SEED0 = 5000  # held-out seeds SEED0 + i; training data used 2100063–2100122 (docs/policy.md)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policies", default=",".join(VARIANTS))
    ap.add_argument("--tasks", default="door,door_no_closer,wipe")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default="fwbc_out/closed_loop_shipped")
    a = ap.parse_args()
    torch.set_num_threads(1)
    out = Path(a.out)
    log = TrialLog(out / "trials.jsonl", key=lambda r: (r["policy"], r["task"], r["seed"]))
    done = log.done
    for task in a.tasks.split(","):
        for i in range(a.seeds):
            for pol in a.policies.split(","):
                key = (pol, task, SEED0 + i)
                if key in done:
                    continue
                with tempfile.TemporaryDirectory() as tmp:
                    r = rollout(pol, task, SEED0 + i, tmp, compensation=VARIANTS[pol])
                r = {
                    k: r[k]
                    for k in (
                        "policy",
                        "task",
                        "seed",
                        "compensation",
                        "stage",
                        "stage_times_s",
                        "fell",
                        "sim_s",
                        "wall_s",
                    )
                }
                log.append(r)
                print(json.dumps(r), flush=True)
    lines = [
        "| policy | compensation | " + " | ".join(a.tasks.split(",")) + " |",
        "|---|---|" + "---|" * len(a.tasks.split(",")),
    ]
    for pol in a.policies.split(","):
        cells = []
        for task in a.tasks.split(","):
            st = [done[(pol, task, SEED0 + i)]["stage"] for i in range(a.seeds) if (pol, task, SEED0 + i) in done]
            cells.append(f"{np.mean(st):.1f} ({'/'.join(map(str, st))})" if st else "–")
        lines.append(f"| {pol} | {VARIANTS[pol]} | " + " | ".join(cells) + " |")
    table = "\n".join(lines) + f"\n\nmean stage reached of 5 (per seed {SEED0}..{SEED0 + a.seeds - 1})\n"
    (out / "table.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
