"""What a DAgger folder's labels say: per folder, the labelled frames, the share whose arm label is
the home pose (the operators' approach and leave phases: drive, hand home), the share with a
closed-gripper label (grasp, press, push, carry, wipe), the share whose label carries a force intent
(the wiping press and strokes, the door's push: read from the stream at each frame's tick), and the
stage the policy reached per episode. A folder whose labels are nearly all "home, open" cannot teach a
grasp, whatever the policy did.
Run: python benchmarks/dagger_labels.py DAGGER_DIR [DAGGER_DIR …] [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fwbc.data.collect import load_frames, read_manifest
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD

CLOSED_BELOW_M = 0.02  # gripper label under half the 0.04 m stroke: closing or closed


def label_shares(folder: Path) -> dict:
    rows = read_manifest(folder)
    if not rows:
        raise SystemExit(f"{folder}: no episodes (no manifest.jsonl)")
    n = home = closed = forced = 0
    per_episode_home, per_episode_force = [], []
    for r in rows:
        fr = load_frames(folder / r["frames"])
        a = fr["action"].astype(np.float64)
        at_home = np.abs(a[:, :6] - HOME_ARM_Q_RAD).sum(axis=1) < 1e-3
        n, home, closed = n + len(a), home + int(at_home.sum()), closed + int((a[:, 6] < CLOSED_BELOW_M).sum())
        per_episode_home.append(round(float(at_home.mean()), 3))
        intent = np.asarray(read_stream(folder / r["stream"])["force_intent"], np.float64)
        at_frame = intent.reshape(len(intent), -1)[np.minimum(fr["tick"], len(intent) - 1)]
        with_force = int((np.abs(at_frame).sum(axis=1) > 1e-6).sum())
        forced += with_force
        per_episode_force.append(with_force)
    return {
        "episodes": len(rows),
        "frames": n,
        "home_arm_share": round(home / n, 4),
        "closed_gripper_share": round(closed / n, 4),
        "force_intent_share": round(forced / n, 4),
        "force_intent_frames_per_episode": per_episode_force,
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
            f"gripper label closed {100 * f['closed_gripper_share']:.1f} %, "
            f"with a force intent {100 * f['force_intent_share']:.1f} %; "
            f"stages {f['stages']}, {f['fell']} fell"
        )
    if a.json:
        write_figures(a.json, figs)


if __name__ == "__main__":
    main()
