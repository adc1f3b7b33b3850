"""How deep a wiping policy sets its press, and whether the force it reads moves that depth.

On the press frames of a collected wiping folder's held-out episodes (the last 20 % by index, as
in training; a frame presses when its ground-truth contact descriptor has s ≥ 2 N·m), this prints
- the operator's press depth: its arm target's E x in B minus the measured arm's E x (FK, cm), the
  offset that makes the force (the board stops the hand, the PD pushes by that much);
- per checkpoint, the chunk's executed arm targets (FK of the 6 joint targets, mean over the chunk,
  deterministic sampling as in the benchmarks: zero noise) against the recorded chunk's (cm): how
  much deeper the policy presses than the operator would at the same frame;
- the force response: the same frames with the force history the policy reads (`observation.
  interaction_est` or `_gt`) scaled by 0, 0.5, 2 and 3 (images, state and prompt unchanged), the
  change of that depth (cm). The operator's feel answers twice its force by backing off; a policy
  whose depth goes up with the force presses further into an overshoot.
Run: python benchmarks/press_depth.py --data FOLDER CHECKPOINT [CHECKPOINT …] [--frames 48] [--json OUT]"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from fwbc.control.wbc import WBC
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.policy.data import PolicyDataset, heldout_dataset
from fwbc.policy.evaluate import presses
from fwbc.policy.train import load_policy

SCALES = (0.0, 0.5, 1.0, 2.0, 3.0)


def press_frames(ds: PolicyDataset, n: int, stride: int = 2) -> list[int]:
    idx = [i for i in range(0, len(ds), stride) if presses(ds[i])]
    return idx[:: max(1, len(idx) // n)][:n]


def ee_x_cm(wbc: WBC, arm_q: torch.Tensor) -> np.ndarray:
    """E x in B (cm) of arm joint vectors (…, 6)."""
    return wbc.ee_positions_body(arm_q.double().numpy())[..., 0] * 100


def operator_depth(ds: PolicyDataset, idx: list[int], wbc: WBC) -> dict:
    d = np.array(
        [ee_x_cm(wbc, ds[i]["action"][0, :6]) - ee_x_cm(wbc, ds[i]["observation.state"][:6]) for i in idx], float
    )
    return {
        "median_cm": round(float(np.median(d)), 2),
        "p5_cm": round(float(np.percentile(d, 5)), 2),
        "p95_cm": round(float(np.percentile(d, 95)), 2),
    }


@torch.no_grad()
def policy_depths(checkpoint: str, data: str, n_frames: int, wbc: WBC) -> dict:
    policy, pre, post = load_policy(checkpoint)
    cfg = policy.config
    policy.eval()
    ds = heldout_dataset(data, cfg, in_memory=True)
    idx = press_frames(ds, n_frames)
    base = torch.utils.data.default_collate([ds[i] for i in idx])
    recorded = ee_x_cm(wbc, base["action"][..., :6]).mean(1)
    noise = torch.zeros(len(idx), cfg.chunk_size, cfg.max_action_dim)
    depth = {}
    for scale in SCALES:
        b = dict(base)
        if cfg.force_batch_keys is not None:
            vk = cfg.force_batch_keys[0]
            b[vk] = base[vk] * scale
        elif scale != 1.0:
            continue  # no force input: nothing to scale
        a = post(policy.predict_action_chunk(pre(b), noise=noise.clone())).float()
        depth[scale] = ee_x_cm(wbc, a[..., :6]).mean(1)
    out = {
        "checkpoint": checkpoint,
        "force_source": cfg.force_source,
        "relative_arm": bool(cfg.use_relative_actions),
        "held_out_episodes": ds.episodes,
        "frames": len(idx),
        "deeper_than_operator_cm": round(float(np.mean(depth[1.0] - recorded)), 2),
        "abs_error_cm": round(float(np.mean(np.abs(depth[1.0] - recorded))), 2),
        "operator": operator_depth(ds, idx, wbc),
    }
    for scale, d in depth.items():
        if scale != 1.0:
            diff = d - depth[1.0]
            out[f"force_x{scale:g}_change_cm"] = {
                "mean": round(float(diff.mean()), 2),
                "sd": round(float(diff.std()), 2),
            }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--data", required=True, help="a collected wiping folder (its held-out episodes are used)")
    ap.add_argument("--frames", type=int, default=48)
    add_json_arg(ap, "docs/policy/press_depth.json")
    args = ap.parse_args()
    wbc = WBC()
    rows = [policy_depths(c, args.data, args.frames, wbc) for c in args.checkpoints]
    held = rows[0].pop("held_out_episodes")  # the same split for every checkpoint (one folder)
    for r in rows[1:]:
        r.pop("held_out_episodes")
    for r in rows:
        resp = "  ".join(f"{k[6:-10]}: {v['mean']:+.2f}±{v['sd']:.2f}" for k, v in r.items() if k.startswith("force_x"))
        print(f"{r['checkpoint']}  ({r['force_source']}, relative arm {r['relative_arm']}, {r['frames']} press frames)")
        print(
            f"  operator's press depth (target − measured E x): {r['operator']['median_cm']:.2f} cm "
            f"[p5 {r['operator']['p5_cm']:.2f}, p95 {r['operator']['p95_cm']:.2f}]"
        )
        print(
            f"  policy's chunk deeper than the operator's: {r['deeper_than_operator_cm']:+.2f} cm "
            f"(mean |error| {r['abs_error_cm']:.2f} cm)"
        )
        print(f"  change of depth with the force history scaled (cm): {resp}")
    write_figures(args.json, {"data": args.data, "held_out_episodes": held, "runs": rows})


if __name__ == "__main__":
    main()
