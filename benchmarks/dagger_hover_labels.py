"""What a door DAgger folder's labels say where the policy's open hand hovers near the handle.

For every frame whose measured gripper is open and whose measured hand (forward kinematics of the
recorded arm state, the base pose from the stream) is within 10 cm of the operator's grasp point,
the label is sorted into: arm home; close (gripper label closed); open with the label's hand within
3 cm of the grasp point (go and grasp); 3–8 cm; beyond 8 cm (pull back, e.g. the pre-grasp pose 12 cm
in front of the handle). Binned by the policy's hand distance (0–3, 3–6, 6–10 cm). Demonstrations
close at the grasp point, so "home" and "pull back" labels there contradict them.
Run: python benchmarks/dagger_hover_labels.py DAGGER_DIR [--episodes N] [--json OUT]"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scipy.spatial.transform import Rotation

from fwbc.data.collect import load_frames, read_manifest
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.episode import start_task
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD

BINS_M = ((0.0, 0.03), (0.03, 0.06), (0.06, 0.10))
OPEN_ABOVE_M = 0.03  # measured finger stroke (of 0.04 m): open
CLOSED_BELOW_M = 0.02  # gripper label: closing or closed


def kind(label: np.ndarray, label_hand_w: np.ndarray, grasp_w: np.ndarray) -> str:
    if np.abs(label[:6] - HOME_ARM_Q_RAD).sum() < 1e-3:
        return "home"
    if label[6] < CLOSED_BELOW_M:
        return "close"
    d = float(np.linalg.norm(label_hand_w - grasp_w))
    if d < 0.03:
        return "open, label hand < 3 cm"
    return "open, label hand 3-8 cm" if d < 0.08 else "open, label hand > 8 cm"


def hover_labels(folder: Path, episodes: int) -> dict:
    counts: dict[str, collections.Counter] = {
        f"{lo * 100:g}-{hi * 100:g} cm": collections.Counter() for lo, hi in BINS_M
    }
    rows = [r for r in read_manifest(folder) if r["task"] == "door"][:episodes]
    for r in rows:
        task, op_cls, _sim, wbc, _s = start_task("door", r["seed"], r["episode"])
        op = op_cls(task, wbc)
        grasp_w = op.grasp_point_world(task, 0.0, 0.0)
        f = load_frames(folder / r["frames"])
        label, state = f["action"].astype(float), f["state"].astype(float)
        t = pq.read_table(folder / r["stream"], columns=["gt_base_pos", "gt_base_quat_wxyz"]).to_pydict()
        pos, quat = np.array(t["gt_base_pos"]), np.array(t["gt_base_quat_wxyz"])
        for i, k in enumerate(np.minimum(f["tick"], len(pos) - 1)):
            if state[i, 6] <= OPEN_ABOVE_M:
                continue
            rot = Rotation.from_quat(quat[k], scalar_first=True).as_matrix()
            hand_w = pos[k] + rot @ wbc.ee_pose_body(state[i, :6]).translation
            d = float(np.linalg.norm(hand_w - grasp_w))
            for (lo, hi), key in zip(BINS_M, counts, strict=True):
                if lo <= d < hi:
                    label_hand_w = pos[k] + rot @ wbc.ee_pose_body(label[i, :6]).translation
                    counts[key][kind(label[i], label_hand_w, grasp_w)] += 1
    return {
        "episodes": len(rows),
        "bins": {
            b: {"frames": sum(c.values()), **{k: round(v / max(sum(c.values()), 1), 3) for k, v in sorted(c.items())}}
            for b, c in counts.items()
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=12, help="the first N door episodes of each folder")
    add_json_arg(ap, "docs/policy/dagger_hover_labels.json")
    a = ap.parse_args()
    figs = {}
    for folder in a.folders:
        figs[str(folder)] = f = hover_labels(folder, a.episodes)
        for b, c in f["bins"].items():
            shares = ", ".join(f"{k} {100 * v:.0f} %" for k, v in c.items() if k != "frames")
            where = f"{folder} ({f['episodes']} episodes), policy's open hand {b} from the grasp point"
            print(f"{where}: {c['frames']} frames; {shares}")
    if a.json:
        write_figures(a.json, figs)


if __name__ == "__main__":
    main()
