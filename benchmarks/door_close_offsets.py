"""Where the door probe's first close at the handle happened, split by what the pads held: the hand's
offset from the operator's grasp pose (world frame, x towards the door), and the arm's state at that
instant read from the rollout's 200 Hz stream — joint tracking error |q_des − q| and joint speed
(norms over six joints) and the base speed — and where the hand goes in the second after it, read from the
probe's 20 Hz rows (x 0.5 s later, the farthest x within 1 s). A close on air with the arm on its target
means the commanded pose was short, not that the servo lagged; a hand that then stops short (rather
than going on to the bar with closed fingers) means the chunk aimed there: a misjudged depth, not a
close issued before the hand arrived.
Run: python benchmarks/door_close_offsets.py PROBE_OUT [PROBE_OUT …]  [--json OUT] (each the --out
folder of benchmarks/door_grasp_probe.py, with its --json record beside it as PROBE_OUT.json)"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from door_grasp_probe import NEAR_HANDLE_CM

from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures


def read_probe(out_dir: Path) -> dict:
    """The door probe's record (PROBE_OUT.json beside its --out folder)."""
    rec = json.loads(out_dir.with_suffix(".json").read_text())
    return rec.get("figures", rec)


def trial_stream(out_dir: Path, seed: int) -> dict:
    """The 200 Hz stream of one probe trial (OUT/seed<SEED>/stream/*.parquet)."""
    return read_stream(next((out_dir / f"seed{seed}" / "stream").glob("*.parquet")))


def first_closes_at_handle(record: dict, out_dir: Path):
    """(trial, its first close within NEAR_HANDLE_CM of the grasp pose, the trial's 200 Hz stream, the
    stream's index at that close) for every trial that closed near the handle."""
    for t in record["trials"]:
        near = [c for c in t["closes"] if c["hand_from_grasp_cm"] < NEAR_HANDLE_CM]
        if near:
            st = trial_stream(out_dir, t["seed"])
            yield t, near[0], st, int(np.searchsorted(st["t_s"], near[0]["t_s"]))


def first_closes(record: dict, out_dir: Path) -> dict[str, list[list[float]]]:
    rows: dict[str, list[list[float]]] = {"bar held": [], "on air": []}
    for t, c, st, i in first_closes_at_handle(record, out_dir):
        track = np.linalg.norm(st["arm_q_des"][i] - st["arm_q"][i])
        arm_speed, base_speed = np.linalg.norm(st["arm_dq"][i]), np.linalg.norm(st["gt_base_vel"][i][:2])
        pr = np.load(out_dir / f"seed{t['seed']}" / "probe_rows.npz")
        x_cm, after = 100 * pr["hand_from_grasp_m"][:, 0], (pr["t_s"] > c["t_s"]) & (pr["t_s"] <= c["t_s"] + 1.0)
        x_later_cm = float(np.interp(c["t_s"] + 0.5, pr["t_s"], x_cm))
        x_max_cm = float(x_cm[after].max()) if after.any() else float("nan")
        kind = "bar held" if c["bar_in_pads"] else "on air"
        rows[kind].append([*c["hand_from_grasp_xyz_cm"], track, arm_speed, base_speed, x_later_cm, x_max_cm])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("probe_out", nargs="+")
    add_json_arg(ap, "docs/policy/validation/door_close_offsets.json")
    a = ap.parse_args()
    figures: dict[str, dict] = {}
    for d in map(Path, a.probe_out):
        for kind, r in first_closes(read_probe(d), d).items():
            if not r:
                print(f"{d.name}: {kind}: none")
                continue
            r = np.array(r)
            m, sd, med = r.mean(0), r.std(0), np.median(r, 0)
            figures.setdefault(d.name, {})[kind] = {
                "n": len(r),
                "offset_mean_cm": m[:3],
                "offset_sd_cm": sd[:3],
                "offset_x_median_cm": med[0],
                "joint_error_median_rad": med[3],
                "joint_speed_median_rps": med[4],
                "base_speed_median_mps": med[5],
                "x_after_0p5s_median_cm": med[6],
                "x_max_within_1s_median_cm": med[7],
                "reached_x_above_minus1cm_within_1s": int((r[:, 7] > -1.0).sum()),
            }
            print(
                f"{d.name}: {kind}: n {len(r)} | offset x/y/z mean {m[0]:+.1f} / {m[1]:+.1f} / {m[2]:+.1f} cm, "
                f"s.d. {sd[0]:.1f} / {sd[1]:.1f} / {sd[2]:.1f}, x median {med[0]:+.1f} | joint error median "
                f"{med[3]:.3f} rad, joint speed {med[4]:.2f} rad/s, base speed {med[5]:.3f} m/s | x median 0.5 s "
                f"later {med[6]:+.1f} cm, farthest within 1 s {med[7]:+.1f} (> −1 cm in {int((r[:, 7] > -1).sum())})"
            )
    write_figures(a.json, figures)


if __name__ == "__main__":
    main()
