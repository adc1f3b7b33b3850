"""Does a wiping policy aim its hand at the stain? The hand's target on the board, policy against operator.

The scripted operator wipes each stain region in a raster it plans from the stain's bounding box
(privileged: `Wipe.stain_boxes`); a policy has to read the stain from its cameras. On the frames of a
collected wiping folder's held-out episodes (the last 20 % by index, as in training) after the pick
and before the Wiping stage, with the eraser held, this compares, per checkpoint, the E position in B
(y: sideways, z: height; FK of the chunk's executed arm joint targets, mean over the chunk,
deterministic sampling as in the benchmarks) with the recorded chunk's, in two phases: `approach`
(no contact yet: ground-truth descriptor s < 2 N·m) and `press` (s ≥ 2 N·m, the strokes). Figures:
- mean |error| in y and z (cm), and the same for the best constant (the recorded targets' mean over
  the frames: what a policy that ignores where the stain is would score at best);
- the slope and R² of the policy's y and z against the recorded ones over the frames (1 and 1: the
  policy moves its target with the operator's, i.e. with the stain and the robot's pose; 0: it does not).
Run: python benchmarks/stain_targeting.py --data FOLDER CHECKPOINT [CHECKPOINT …] [--frames 64] [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from fwbc.control.wbc import WBC
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.policy.data import PolicyDataset, heldout_dataset
from fwbc.policy.evaluate import presses
from fwbc.policy.train import load_policy

WIPING_STAGE = 2  # frames with Approach and Pick done, Wiping not yet


def ee_yz_cm(wbc: WBC, arm_q: torch.Tensor) -> np.ndarray:
    """E (y, z) in B (cm) of arm joint vectors (…, 6) → (…, 2)."""
    return wbc.ee_positions_body(arm_q.double().numpy())[..., 1:] * 100


def phase_frames(ds: PolicyDataset, folder: str, n: int) -> dict[str, list[int]]:
    """Dataset indices of up to n frames per phase, evenly spread over the phase's frames."""
    stages: dict[int, np.ndarray] = {}
    phases: dict[str, list[int]] = {"approach": [], "press": []}
    for i in range(len(ds)):
        it = ds[i]
        ep, j = int(it["fwbc_episode"].reshape(-1)[0]), int(it["frame_index"])
        if ep not in stages:
            with np.load(Path(folder) / "frames" / f"ep_{ep:06d}.npz") as z:
                stages[ep] = z["stage"].copy()
        if stages[ep][j] != WIPING_STAGE or float(it["observation.gripper_held"].reshape(-1)[0]) < 0.5:
            continue
        phases["press" if presses(it) else "approach"].append(i)
    return {k: v[:: max(1, len(v) // n)][:n] for k, v in phases.items()}


def fit(recorded: np.ndarray, predicted: np.ndarray) -> dict:
    """Error, the constant's error, and the slope / R² of predicted on recorded (one coordinate, cm)."""
    slope, icpt = np.polyfit(recorded, predicted, 1)
    resid = predicted - (slope * recorded + icpt)
    r2 = 1.0 - resid.var() / max(predicted.var(), 1e-12)
    return {
        "abs_error_cm": round(float(np.mean(np.abs(predicted - recorded))), 2),
        "constant_abs_error_cm": round(float(np.mean(np.abs(recorded - recorded.mean()))), 2),
        "slope": round(float(slope), 2),
        "r2": round(float(r2), 2),
    }


@torch.no_grad()
def targeting(checkpoint: str, data: str, n_frames: int, wbc: WBC) -> dict:
    policy, pre, post = load_policy(checkpoint)
    cfg = policy.config
    policy.eval()
    ds = heldout_dataset(data, cfg, in_memory=True)
    out = {
        "held_out_episodes": ds.episodes,
        "checkpoint": checkpoint,
        "force_source": cfg.force_source,
        "relative_arm": bool(cfg.use_relative_actions),
    }
    for phase, idx in phase_frames(ds, data, n_frames).items():
        if len(idx) < 3:
            out[phase] = {"frames": len(idx)}
            continue
        batch = torch.utils.data.default_collate([ds[i] for i in idx])
        recorded = ee_yz_cm(wbc, batch["action"][..., :6]).mean(1)
        noise = torch.zeros(len(idx), cfg.chunk_size, cfg.max_action_dim)
        a = post(policy.predict_action_chunk(pre(batch), noise=noise)).float()
        predicted = ee_yz_cm(wbc, a[..., :6]).mean(1)
        out[phase] = {
            "frames": len(idx),
            "y": fit(recorded[:, 0], predicted[:, 0]),
            "z": fit(recorded[:, 1], predicted[:, 1]),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--data", required=True, help="a collected wiping folder (its held-out episodes are used)")
    ap.add_argument("--frames", type=int, default=64, help="frames per phase")
    add_json_arg(ap, "docs/policy/stain_targeting.json")
    args = ap.parse_args()
    wbc = WBC()
    rows = [targeting(c, args.data, args.frames, wbc) for c in args.checkpoints]
    held = rows[0]["held_out_episodes"]  # the same split for every checkpoint (one folder)
    for r in rows:
        r.pop("held_out_episodes")
    for r in rows:
        print(f"{r['checkpoint']}  ({r['force_source']}, relative arm {r['relative_arm']})")
        for phase in ("approach", "press"):
            p = r[phase]
            if "y" not in p:
                print(f"  {phase}: {p['frames']} frames, too few")
                continue
            cells = "   ".join(
                f"{c}: |err| {p[c]['abs_error_cm']:.1f} cm (constant {p[c]['constant_abs_error_cm']:.1f}), "
                f"slope {p[c]['slope']:+.2f}, R² {p[c]['r2']:.2f}"
                for c in ("y", "z")
            )
            print(f"  {phase:8s} ({p['frames']} frames)  {cells}")
    write_figures(args.json, {"data": args.data, "held_out_episodes": held, "runs": rows})


if __name__ == "__main__":
    main()
