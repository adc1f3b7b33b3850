"""Collection throughput: episodes per hour per task, with and without the three cameras (15 Hz),
in one process and in `--workers` processes (same plan, `fwbc collect --workers`), including the
LeRobot export (written as shards in parallel and merged by LeRobot's aggregate_datasets).
Target (issue 20): ≥ 1.8× with 2 workers on a 2-core machine. One untimed episode first (the first
LeRobot dataset and camera context of a process cost seconds). Run it on an otherwise idle machine:
python benchmarks/collect_speed.py [--episodes 4] [--tasks door,wipe] [--workers 1,2] [--image-px 64]
    [--json docs/dataset/collect_speed.json]"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from fwbc.eval.report import add_json_arg, write_figures  # noqa: E402
from fwbc.runtime.collect import collect  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--tasks", default="pick_place,door,wipe")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--image-px", type=int, default=96)
    ap.add_argument("--cameras", default="no,yes", help="cells without and/or with the three cameras")
    add_json_arg(ap, "docs/dataset/collect_speed.json")
    a = ap.parse_args()
    figs = {"episodes_per_cell": a.episodes, "image_px": a.image_px, "cells": []}
    workers = [int(w) for w in a.workers.split(",")]
    print(f"{a.episodes} episodes per cell, {a.image_px} px cameras, os.cpu_count() = {os.cpu_count()}")
    head = f"{'task':<12}{'cameras':>8}{'workers':>8}{'episodes/h':>12}{'s/episode':>11}{'sim s/ep':>10}"
    print(head + f"{'speed-up':>10}")
    with tempfile.TemporaryDirectory() as tmp:  # untimed: first-use costs (LeRobot's dataset writer, EGL)
        collect(tmp, task=a.tasks.split(",")[0], episodes=1, seed=99, image_px=a.image_px, progress=False)
    for task in a.tasks.split(","):
        for cams in [c == "yes" for c in a.cameras.split(",")]:
            base = None
            for w in workers:
                with tempfile.TemporaryDirectory() as tmp:
                    t0 = time.perf_counter()
                    rows = collect(
                        tmp,
                        task=task,
                        episodes=a.episodes,
                        seed=0,
                        cameras=cams,
                        image_px=a.image_px,
                        progress=False,
                        workers=w,
                    )
                    wall = (time.perf_counter() - t0) / a.episodes
                base = base or wall
                sim_s = sum(r["seconds"] for r in rows) / len(rows)
                figs["cells"].append(
                    {"task": task, "cameras": cams, "workers": w, "episodes_per_h": 3600 / wall, "s_per_episode": wall}
                    | {"sim_s_per_episode": sim_s, "speed_up": base / wall}
                )
                print(
                    f"{task:<12}{'yes' if cams else 'no':>8}{w:>8}{3600 / wall:>12.0f}{wall:>11.1f}{sim_s:>10.1f}"
                    f"{base / wall:>9.2f}×"
                )

    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
