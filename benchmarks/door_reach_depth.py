"""Does a learned policy's door grasp follow the bar, or reach to one fixed place? For each trial's first
close at the handle (benchmarks/door_grasp_probe.py's --out folders) the bar (the operator's grasp
point) and the hand in the base frame B at that instant: the spread of each along B's x (the approach)
and the slope of the hand's x on the bar's x across trials (1: the reach follows the bar; 0: the hand
goes to one place in B whatever the base's parking left). The same bar position at the Grasp stage of
demonstration folders (`fwbc collect` output) says how much the operator's own parking varied.
Run: python benchmarks/door_reach_depth.py [--probes PROBE_OUT …] [--demos DATA …] [--json OUT]"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from door_grasp_probe import NEAR_HANDLE_CM

from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.episode import start_task
from fwbc.teleop.door import DoorOperator


def world_to_base_xy(xy_w: np.ndarray, base_pos: np.ndarray, base_quat_wxyz: np.ndarray) -> np.ndarray:
    """A world point's x, y in the base frame (yaw only: the base stays level to within a few degrees)."""
    w, x, y, z = base_quat_wxyz
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    d = np.asarray(xy_w)[:2] - np.asarray(base_pos)[:2]
    return np.array([np.cos(yaw) * d[0] + np.sin(yaw) * d[1], -np.sin(yaw) * d[0] + np.cos(yaw) * d[1]])


def bar_world(task_name: str, seed: int, episode: int = 0, variant: str = "", task_params=()) -> np.ndarray:
    task, *_ = start_task(task_name, seed, episode, variant, task_params=task_params)
    return np.asarray(DoorOperator.grasp_point_world(task, 0.0, 0.0))


def probe_rows(out_dir: Path) -> np.ndarray:
    """Rows (bar x, bar y, hand x, hand y in B, m; bar held 0/1), one per trial with a close at the handle."""
    rec = json.loads(out_dir.with_suffix(".json").read_text())
    rec = rec.get("figures", rec)
    rows = []
    for t in rec["trials"]:
        near = [c for c in t["closes"] if c["hand_from_grasp_cm"] < NEAR_HANDLE_CM]
        if not near:
            continue
        c = near[0]
        st = read_stream(next((out_dir / f"seed{t['seed']}" / "stream").glob("*.parquet")))
        i = int(np.searchsorted(st["t_s"], c["t_s"]))
        bar = bar_world("door", t["seed"])
        hand = bar + np.asarray(c["hand_from_grasp_xyz_cm"]) / 100
        pos, quat = st["gt_base_pos"][i], st["gt_base_quat_wxyz"][i]
        rows.append([*world_to_base_xy(bar, pos, quat), *world_to_base_xy(hand, pos, quat), c["bar_in_pads"]])
    return np.array(rows, float).reshape(-1, 5)


def demo_rows(data: Path) -> np.ndarray:
    """The bar in B at each door-with-closer demonstration's Grasp stage (x, y; m)."""
    rows = []
    for line in (data / "manifest.jsonl").read_text().splitlines():
        m = json.loads(line)
        if m["task"] != "door" or len(m["stage_times_s"]) < 2:
            continue
        st = read_stream(data / m["stream"])
        i = int(np.searchsorted(st["t_s"], m["stage_times_s"][1]))
        bar = bar_world("door", m["seed"], m["episode"], m.get("variant", ""), tuple(m.get("task_params", ())))
        rows.append(world_to_base_xy(bar, st["gt_base_pos"][i], st["gt_base_quat_wxyz"][i]))
    return np.array(rows, float).reshape(-1, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--probes", nargs="*", default=[])
    ap.add_argument("--demos", nargs="*", default=[])
    add_json_arg(ap, "docs/policy/validation/door_reach_depth.json")
    a = ap.parse_args()
    figures: dict[str, dict] = {"demos": {}, "probes": {}}
    for d in map(Path, a.demos):
        r = demo_rows(d)
        figures["demos"][d.name] = f = {"n": len(r), "bar_x_mean_m": r[:, 0].mean(), "bar_x_sd_cm": 100 * r[:, 0].std()}
        print(
            f"{d.name}: {len(r)} door demonstrations, bar in B at Grasp x {f['bar_x_mean_m']:.3f} m, "
            f"s.d. {f['bar_x_sd_cm']:.1f} cm"
        )
    for d in map(Path, a.probes):
        r = probe_rows(d)
        slope = float(np.polyfit(r[:, 0], r[:, 2], 1)[0])
        figures["probes"][d.name] = f = {
            "n": len(r),
            "bar_x_sd_cm": 100 * r[:, 0].std(),
            "hand_x_sd_cm": 100 * r[:, 2].std(),
            "slope_hand_x_on_bar_x": slope,
            "miss_x_sd_cm": 100 * (r[:, 2] - r[:, 0]).std(),
        }
        print(
            f"{d.name}: {len(r)} first closes at the handle, bar in B x s.d. {f['bar_x_sd_cm']:.1f} cm, hand "
            f"{f['hand_x_sd_cm']:.1f} cm, slope hand on bar {slope:.2f}, miss (hand − bar) s.d. "
            f"{f['miss_x_sd_cm']:.1f} cm"
        )
    write_figures(a.json, figures)


if __name__ == "__main__":
    main()
