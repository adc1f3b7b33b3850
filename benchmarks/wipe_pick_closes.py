"""Every gripper close of a wiping rollout, read from its 200 Hz stream: when it starts, the finger
stroke 0.3 s in (the eraser between the pads holds one finger near 23 mm; 40 mm is open, ≈ 0 is air),
how long it stays closed, the stage when it opens — and, from the rollout's 15 Hz frames file, when the
loop's episode memory `gripper_held` latched (the value the policy read) and when the first chunk
predicted after it took over. A close that holds the eraser, latches the bit and opens again before the
Pick stage is the "grasp read as Place" failure (docs/policy.md).
Run: python benchmarks/wipe_pick_closes.py ROLLOUT_OUT [ROLLOUT_OUT …] [--json OUT] (each the --out folder
of `fwbc rollout --task wipe`)"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fwbc.data.collect import GRIPPER_HELD_Q_M, load_frames
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures

CLOSED_BELOW_M = GRIPPER_HELD_Q_M[1]  # one finger's stroke below this: closed on something or on air
STROKE_AFTER_S = 0.3


def closes(stream: dict, frames: dict) -> dict:
    """The closes of one 200 Hz stream; from its frames, the latch time and the first chunk that took
    over after it (None: never latched, or no chunk after it)."""
    t, stage = np.asarray(stream["t_s"], float), np.asarray(stream["stage"]).reshape(-1)
    finger = np.asarray(stream["gripper_q"], float).reshape(len(t), -1)[:, 0]
    closed = finger < CLOSED_BELOW_M
    out, i = [], 0
    while i < len(t):
        if closed[i] and (i == 0 or not closed[i - 1]):
            j = i
            while j < len(t) and closed[j]:
                j += 1
            k = min(int(np.searchsorted(t, t[i] + STROKE_AFTER_S)), len(t) - 1)
            out.append(
                {
                    "t_s": float(t[i]),
                    "stroke_mm": float(finger[k] * 1000),
                    "closed_s": float(t[j - 1] - t[i]),
                    "stage_at_open": int(stage[j - 1]),
                }
            )
            i = j
        else:
            i += 1
    held, frame_t = np.asarray(frames["gripper_held"]) > 0.5, np.asarray(frames["t_s"], float)
    latch = float(frame_t[int(np.argmax(held))]) if held.any() else None
    ready = np.asarray(frames.get("chunk_t_ready_s", []), float)
    after = ready[ready >= latch] if latch is not None else ready[:0]
    return {
        "closes": out,
        "latch_t_s": latch,
        "first_chunk_after_latch_s": float(after[0]) if len(after) else None,
        "final_stage": int(stage[-1]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rollouts", nargs="+", type=Path)
    add_json_arg(ap, "docs/policy/validation/wipe_pick_closes_wipeonly2x.json")
    args = ap.parse_args()
    rows = []
    for out_dir in args.rollouts:
        info = json.loads(next(out_dir.glob("rollout_ep_*.json")).read_text())
        stream = read_stream(next((out_dir / "stream").glob("*.parquet")))
        frames = load_frames(next((out_dir / "frames").glob("*.npz")))
        row = {"rollout": str(out_dir), "policy": info["policy"], "seed": info["seed"], **closes(stream, frames)}
        rows.append(row)
        said = "; ".join(
            f"{c['t_s']:.1f} s: {c['stroke_mm']:.1f} mm, closed {c['closed_s']:.1f} s, stage {c['stage_at_open']}"
            for c in row["closes"]
        )
        latch = f"latch {row['latch_t_s']} s, next chunk {row['first_chunk_after_latch_s']} s"
        print(f"{out_dir} (seed {row['seed']}): {latch}, final stage {row['final_stage']} | {said or 'no close'}")
    write_figures(args.json, {"rollouts": rows})


if __name__ == "__main__":
    main()
