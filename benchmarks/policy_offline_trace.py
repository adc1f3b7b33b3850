"""A checkpoint's predictions along a held-out demonstration, beside the operator's labels: does the
policy follow the demonstration offline (then a closed-loop failure is distribution shift), or not
(underfitting)? Deterministic sampling (noise 0); first action of each chunk.
python benchmarks/policy_offline_trace.py --policy CK --data DATA [--task wipe] [--every 8] [--frames 200]
    [--json docs/policy/offline_trace_CK.json]"""

from __future__ import annotations

import argparse
import logging

import numpy as np
import torch

from fwbc.eval.report import add_json_arg, write_figures

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
TASK_WORDS = {"wipe": "eraser", "door": "door"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--task", choices=sorted(TASK_WORDS), default="wipe")
    ap.add_argument("--every", type=int, default=8, help="query every K-th frame")
    ap.add_argument("--frames", type=int, default=200, help="first frames of the episode")
    add_json_arg(ap, "docs/policy/offline_trace_RUN.json")
    a = ap.parse_args()
    from fwbc.policy.data import heldout_dataset
    from fwbc.policy.train import load_policy

    torch.set_num_threads(1)
    policy, pre, post = load_policy(a.policy)
    policy.eval()
    cfg = policy.config
    ds = heldout_dataset(a.data, cfg, in_memory=True)
    eps, starts = ds.memory
    pick = next(e for e in range(len(eps)) if TASK_WORDS[a.task] in str(eps[e]["task_text"]))

    def first_action(item) -> np.ndarray:
        b = {k: (v.unsqueeze(0) if isinstance(v, torch.Tensor) else [v]) for k, v in item.items()}
        noise = torch.zeros(1, cfg.chunk_size, cfg.max_action_dim)
        with torch.no_grad():
            return post(policy.predict_action_chunk(pre(b), noise=noise)[..., :16])[0, 0].numpy()

    act = eps[pick]["action"]
    rows = []
    print(f"{a.policy}: held-out {a.task} episode {pick} ({len(act)} frames), label | prediction")
    for j in range(0, min(len(act), a.frames), a.every):
        p = first_action(ds[int(starts[pick]) + j])
        lab = act[j]
        rows.append({"frame": j, "label": lab.tolist(), "pred": p.tolist()})
        print(
            f" frame {j:3d}  base {lab[7:10].round(2)} E {lab[10:13].round(2)} grip {lab[6]:.3f}"
            f" | base {p[7:10].round(2)} E {p[10:13].round(2)} grip {p[6]:.3f}"
        )
    lab, pred = np.array([r["label"] for r in rows]), np.array([r["pred"] for r in rows])
    figs = {
        "policy": a.policy,
        "episode": pick,
        "max_abs_err_base_mps": float(np.abs(pred[:, 7:10] - lab[:, 7:10]).max()),
        "max_abs_err_ee_m": float(np.abs(pred[:, 10:13] - lab[:, 10:13]).max()),
        "max_abs_err_gripper_m": float(np.abs(pred[:, 6] - lab[:, 6]).max()),
        "rows": rows,
    }
    print({k: round(v, 3) for k, v in figs.items() if k.startswith("max")})
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
