"""Issue 14's two action-quality targets for a pi05_force checkpoint, on held-out episodes (open loop
on recorded observations):
- hand scatter: at one observation, 20 flow-matching noise draws; the hand position (Pinocchio FK of
  the predicted arm targets, base frame) at each of the executed chunk steps, RMS distance to the
  draws' mean, averaged over steps and frames. Target ≤ 1 cm.
- chunk-boundary jump: chunks queried every `n_action_steps` frames along an episode; the arm target
  jump from the last executed action of one chunk to the first of the next, summed over the 6 joints,
  against the operator's per-frame motion (recorded actions). Target ≤ 2× the operator's.
The checkpoint's own noise scale is used unless --noise-scale is given.

Run: python benchmarks/policy_smoothness.py --policy RUN --data DATA [--frames 12] [--draws 20] [--json F]
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
import torch

from fwbc.eval.report import add_json_arg, write_figures

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--frames", type=int, default=12, help="observations for the scatter")
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--episodes", type=int, default=4, help="held-out episodes for the chunk-boundary jump")
    ap.add_argument("--noise-scale", type=float, default=None)
    add_json_arg(ap, "docs/policy/smoothness_RUN.json")
    a = ap.parse_args()
    from fwbc.policy.data import heldout_dataset
    from fwbc.policy.train import load_policy
    from fwbc.robot.pin_model import PinRobot

    torch.set_num_threads(1)
    policy, pre, post = load_policy(a.policy)
    policy.eval()
    cfg = policy.config
    scale = cfg.inference_noise_scale if a.noise_scale is None else a.noise_scale
    ds = heldout_dataset(a.data, cfg, in_memory=True)
    import pinocchio

    robot = PinRobot.build()
    q_neutral = pinocchio.neutral(robot.model)  # base at the origin: the hand comes out in the base frame

    def hand_b(arm_q: np.ndarray) -> np.ndarray:
        q = q_neutral.copy()
        q[robot.arm_q_idx] = arm_q
        return robot.ee_placement(q).translation

    def chunk(item, seed: int) -> np.ndarray:
        b = {k: (v.unsqueeze(0) if isinstance(v, torch.Tensor) else [v]) for k, v in item.items()}
        gen = torch.Generator().manual_seed(seed)
        noise = scale * torch.randn(1, cfg.chunk_size, cfg.max_action_dim, generator=gen)
        with torch.no_grad():
            return post(policy.predict_action_chunk(pre(b), noise=noise)[..., :16])[0].numpy()

    k = cfg.n_action_steps
    idx = np.linspace(0, len(ds) - 1, a.frames).astype(int)
    scatter = []
    for i in idx:
        item = ds[int(i)]
        hands = np.array([[hand_b(c[j, :6]) for j in range(k)] for c in (chunk(item, s) for s in range(a.draws))])
        scatter.append(np.sqrt(((hands - hands.mean(0)) ** 2).sum(-1).mean(0)).mean())
    eps, starts = ds.memory
    jumps, op = [], []
    for e in range(min(a.episodes, len(eps))):
        n = len(eps[e]["action"])
        prev = None
        for j in range(0, n - k, k):
            c = chunk(ds[int(starts[e]) + j], 1000 + j)
            if prev is not None:
                jumps.append(np.abs(c[0, :6] - prev[k - 1, :6]).sum())
            prev = c
        act = eps[e]["action"][:, :6]
        op.append(np.abs(np.diff(act, axis=0)).sum(1))
    op_motion = float(np.mean(np.concatenate(op)))
    print(f"{a.policy}: noise scale {scale}, {a.frames} held-out observations × {a.draws} draws")
    print(f"  hand scatter (RMS to the mean, executed steps): {1e2 * np.mean(scatter):.2f} cm (target ≤ 1 cm)")
    print(
        f"  chunk-boundary jump of the arm target: {np.mean(jumps):.3f} rad summed over 6 joints "
        f"(operator per frame {op_motion:.3f}; ratio {np.mean(jumps) / op_motion:.1f}×, target ≤ 2×)"
    )

    figs = {"policy": a.policy, "noise_scale": scale, "frames": a.frames, "draws": a.draws, "episodes": a.episodes}
    figs |= {
        "hand_scatter_cm": 1e2 * np.mean(scatter),
        "chunk_jump_rad": np.mean(jumps),
        "operator_per_frame_rad": op_motion,
    }
    write_figures(a.json, figs | {"jump_over_operator": np.mean(jumps) / op_motion})


if __name__ == "__main__":
    main()
