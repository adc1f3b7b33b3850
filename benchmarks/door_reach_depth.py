"""Does a learned policy's door grasp follow the bar, or reach to one fixed place? For each trial's first
close at the handle (benchmarks/door_grasp_probe.py's --out folders) the bar (the operator's grasp
point) and the hand in the base frame B at that instant: the spread of each along B's x (the approach)
and the slope of the hand's x on the bar's x across trials (1: the reach follows the bar; 0: the hand
goes to one place in B whatever the base's parking left). The same bar position at the Grasp stage of
demonstration folders (`fwbc collect` output) says how much the operator's own parking varied.
Run: python benchmarks/door_reach_depth.py [--probes PROBE_OUT …] [--demos DATA …] [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
from door_close_offsets import first_closes_at_handle, read_probe

from fwbc.data.collect import read_manifest
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.episode import start_task
from fwbc.teleop.door import DoorOperator


def world_to_base_xy(p_world: np.ndarray, base_pos: np.ndarray, base_quat_wxyz: np.ndarray) -> np.ndarray:
    """A world point's x, y in the base frame B, from B's recorded pose."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(base_quat_wxyz, float))
    return (rot.reshape(3, 3).T @ (np.asarray(p_world, float) - np.asarray(base_pos, float)))[:2]


def bar_world(task_name: str, seed: int, episode: int = 0, variant: str = "", task_params=()) -> np.ndarray:
    task, *_ = start_task(task_name, seed, episode, variant, task_params=task_params)
    return np.asarray(DoorOperator.grasp_point_world(task, 0.0, 0.0))


def probe_rows(out_dir: Path) -> np.ndarray:
    """Rows (bar x, bar y, hand x, hand y in B, m; bar held 0/1), one per trial with a close at the handle."""
    rows = []
    for t, c, st, i in first_closes_at_handle(read_probe(out_dir), out_dir):
        bar = bar_world("door", t["seed"])
        hand = bar + np.asarray(c["hand_from_grasp_xyz_cm"]) / 100
        pos, quat = st["gt_base_pos"][i], st["gt_base_quat_wxyz"][i]
        rows.append([*world_to_base_xy(bar, pos, quat), *world_to_base_xy(hand, pos, quat), c["bar_in_pads"]])
    return np.array(rows, float).reshape(-1, 5)


def demo_rows(data: Path) -> np.ndarray:
    """The bar in B at each door-with-closer demonstration's Grasp stage (x, y; m)."""
    rows = []
    for m in read_manifest(data):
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
