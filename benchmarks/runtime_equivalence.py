"""(Historical: run it at commit 0338a41. Issue 13 moved the operator behind the 15 Hz action
interface, so today's operator differs from the pre-runtime one by design.)

The scripted operator through the one runtime reaches, seed for seed, the same stages (and runs
the same number of ticks) as the pre-runtime collection code did: `docs/runtime/operator_stages_before.json`
was written by the old `fwbc.data.collect.run_episode` (commit 5a207b3) on 20 seeds per task."""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from tqdm import tqdm

from fwbc.runtime.episode import run_episode

BEFORE = Path(__file__).resolve().parent.parent / "docs" / "runtime" / "operator_stages_before.json"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    a = ap.parse_args()
    before = json.loads(BEFORE.read_text())
    total = same = 0
    with tempfile.TemporaryDirectory() as tmp:
        for task, rows in before.items():
            n_same = 0
            for row in tqdm(rows[: a.seeds], desc=task, unit="ep"):
                r = run_episode(task, 0, row["seed"], Path(tmp) / task, cameras=False)
                ok = (r.stage, r.n_ticks, r.fell) == (row["stage"], row["n_ticks"], row["fell"])
                n_same += ok
                if not ok:
                    print(
                        f"  {task} seed {row['seed']}: before stage {row['stage']} / {row['n_ticks']} ticks, "
                        f"now {r.stage} / {r.n_ticks}"
                    )
            print(f"RESULT {task:<15} {n_same}/{len(rows[: a.seeds])} seeds identical (stage, ticks, fell)", flush=True)
            total += len(rows[: a.seeds])
            same += n_same
    print(f"RESULT all: {same}/{total}")


if __name__ == "__main__":
    main()
