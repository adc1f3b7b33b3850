"""Why door trials that turn the handle (Manipulate, stage 3) never reach Push (stage 4: the door held
open past 1.1 rad by the hand), read from each trial's 200 Hz stream after its first Manipulate tick:
- "body through, hand off": the base ends beyond the Cross line — it went through the doorway after the
  hand let go (a door rammed open by the body does not count as Push);
- "wedged": the executed base command is ≥ WEDGE_CMD_MPS forward while the base moves < WEDGE_SPEED_MPS
  for ≥ WEDGE_S in total — the body is stuck on the door or its frame;
- "out of time": Manipulate came less than LATE_S before the trial's end (the operator needs ≈ 6 s
  from Manipulate to Push);
- "stopped": none of these.
Run: python benchmarks/door_push_stalls.py PROBE_OUT [PROBE_OUT …] [--json OUT] (each the --out folder
of benchmarks/door_grasp_probe.py)"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
from door_close_offsets import trial_stream

from fwbc.eval.report import add_json_arg, write_figures
from fwbc.sim.tasks.door import Door

WEDGE_CMD_MPS, WEDGE_SPEED_MPS, WEDGE_S = 0.05, 0.02, 2.0
LATE_S = 12.0
STREAM_HZ = 200.0
KINDS = ("body through, hand off", "wedged", "out of time", "stopped")


def classify(stream: dict, wall_x_m: float, trial_s: float) -> dict:
    """One stage-3 trial's stall: its kind and the figures it was read from."""
    stage, pos = np.asarray(stream["stage"]), np.asarray(stream["gt_base_pos"])
    i3 = int(np.argmax(stage >= 3))
    cmd_x = np.asarray(stream["base_cmd_exec"])[i3:, 0]
    speed = np.linalg.norm(np.asarray(stream["gt_base_vel"])[i3:, :2], axis=1)
    wedged_s = float(((cmd_x >= WEDGE_CMD_MPS) & (speed < WEDGE_SPEED_MPS)).sum() / STREAM_HZ)
    t3 = float(stream["t_s"][i3])
    cross_x = wall_x_m + Door.wall_thickness_m + Door.cross_margin_m
    if pos[-1, 0] > cross_x:
        kind = KINDS[0]
    elif wedged_s >= WEDGE_S:
        kind = KINDS[1]
    elif trial_s - t3 < LATE_S:
        kind = KINDS[2]
    else:
        kind = KINDS[3]
    return {
        "kind": kind,
        "manipulate_t_s": t3,
        "wedged_s": wedged_s,
        "base_end_xy_m": pos[-1, :2],
        "base_y_min_after_m": float(pos[i3:, 1].min()),
    }


def stalls(out_dir: Path) -> list[dict]:
    """Every trial of one probe folder whose last stage is Manipulate, classified."""
    rows = []
    for d in sorted(out_dir.glob("seed*")):
        rec = json.loads((d / "rollout_ep_000000.json").read_text())
        if rec["stage"] != 3:
            continue
        st = trial_stream(out_dir, rec["seed"])
        rows.append({"seed": rec["seed"], **classify(st, rec["task_values"]["wall_x_m"], rec["sim_s"])})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("probe_out", nargs="+")
    add_json_arg(ap, "docs/policy/validation/door_push_stalls.json")
    a = ap.parse_args()
    figures: dict[str, dict] = {}
    for d in map(Path, a.probe_out):
        rows = stalls(d)
        n = Counter(r["kind"] for r in rows)
        figures[d.name] = {"counts": {k: n[k] for k in KINDS}, "trials": rows}
        print(f"{d.name}: {len(rows)} trials stop at Manipulate: " + ", ".join(f"{k} {n[k]}" for k in KINDS))
        for r in rows:
            x, y = r["base_end_xy_m"]
            print(
                f"  seed {r['seed']}: {r['kind']} (Manipulate at {r['manipulate_t_s']:.1f} s, wedged "
                f"{r['wedged_s']:.1f} s, base ends at x {x:.2f} y {y:+.2f} m, "
                f"lowest y after {r['base_y_min_after_m']:+.2f})"
            )
    write_figures(a.json, figures)


if __name__ == "__main__":
    main()
