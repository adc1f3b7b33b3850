"""Collection throughput on one core: episodes per hour per task, with and without the three
96 px cameras (15 Hz), including the LeRobot export of those episodes."""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from fwbc.runtime.collect import collect  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--tasks", default="pick_place,door,wipe")
    a = ap.parse_args()
    print(f"{'task':<12}{'cameras':>8}{'episodes/h':>12}{'s/episode':>11}{'sim s/episode':>15}")
    for task in a.tasks.split(","):
        for cams in (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                rows = collect(tmp, task=task, episodes=a.episodes, seed=0, cameras=cams, progress=False)
                wall = (time.perf_counter() - t0) / a.episodes
            sim_s = sum(r["seconds"] for r in rows) / len(rows)
            print(f"{task:<12}{'yes' if cams else 'no':>8}{3600 / wall:>12.0f}{wall:>11.1f}{sim_s:>15.1f}")


if __name__ == "__main__":
    main()
