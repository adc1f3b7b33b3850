"""Replaying a collected episode's recorded 15 Hz actions on its seed reproduces its stage timeline
(the operator acts only through the action; the sim is deterministic).

`python benchmarks/replay_exact.py --episodes 50 --tasks door,door_no_closer,wipe,pick_place`
prints, per task, how many of N replays reproduce the stage timeline exactly (target: all);
`--json docs/tasks/replay_exact.json` keeps the figures.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from tqdm import tqdm

from fwbc.data.collect import append_manifest
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.episode import replay_episode, run_episode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--tasks", default="door,door_no_closer,wipe,pick_place")
    ap.add_argument("--seed0", type=int, default=40_000)
    add_json_arg(ap, "docs/tasks/replay_exact.json")
    a = ap.parse_args()
    figs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for task in a.tasks.split(","):
            data = Path(tmp) / task
            same, stages = 0, []
            for i in tqdm(range(a.episodes), desc=task, unit="ep"):
                rec = run_episode(task, i, a.seed0 + i, data, cameras=False)
                append_manifest(data, rec)
                res = replay_episode(data, i, Path(tmp) / f"{task}_replay")
                same += res["same_stage_timeline"]
                stages.append(rec.stage)
            print(
                f"RESULT {task:<16} {same}/{a.episodes} replays reproduce the stage timeline "
                f"(recorded stages reached: {sorted(stages)})",
                flush=True,
            )
            figs[task] = {"episodes": a.episodes, "same_stage_timeline": same, "recorded_stages": sorted(stages)}
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
