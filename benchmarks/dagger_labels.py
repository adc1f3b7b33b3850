"""What a DAgger folder's labels say: per folder, the labelled frames, the share whose arm label is
the home pose (the operators' approach and leave phases: drive, hand home), the share with a
closed-gripper label (grasp, press, push, carry, wipe), and the stage the policy reached per episode.
A folder whose labels are nearly all "home, open" cannot teach a grasp, whatever the policy did.
Run: python benchmarks/dagger_labels.py DAGGER_DIR [DAGGER_DIR …] [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fwbc.data.collect import load_frames, read_manifest
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD

CLOSED_BELOW_M = 0.02  # gripper label under half the 0.04 m stroke: closing or closed


def label_shares(folder: Path) -> dict:
    rows = read_manifest(folder)
    if not rows:
        raise SystemExit(f"{folder}: no episodes (no manifest.jsonl)")
    n = home = closed = 0
    per_episode_home = []
    for r in rows:
        a = load_frames(folder / r["frames"])["action"].astype(np.float64)
        at_home = np.abs(a[:, :6] - HOME_ARM_Q_RAD).sum(axis=1) < 1e-3
        n, home, closed = n + len(a), home + int(at_home.sum()), closed + int((a[:, 6] < CLOSED_BELOW_M).sum())
        per_episode_home.append(round(float(at_home.mean()), 3))
    return {
        "episodes": len(rows),
        "frames": n,
        "home_arm_share": round(home / n, 4),
        "closed_gripper_share": round(closed / n, 4),
        "stages": [int(r["stage"]) for r in rows],
        "fell": sum(bool(r.get("fell")) for r in rows),
        "home_arm_share_per_episode": per_episode_home,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folders", nargs="+", type=Path)
    add_json_arg(ap, "docs/policy/dagger_labels.json")
    a = ap.parse_args()
    figs = {}
    for folder in a.folders:
        f = label_shares(folder)
        figs[str(folder)] = f
        print(
            f"{folder}: {f['episodes']} episodes, {f['frames']} frames; "
            f"arm label home {100 * f['home_arm_share']:.1f} %, "
            f"gripper label closed {100 * f['closed_gripper_share']:.1f} %; "
            f"stages {f['stages']}, {f['fell']} fell"
        )
    if a.json:
        write_figures(a.json, figs)


if __name__ == "__main__":
    main()
