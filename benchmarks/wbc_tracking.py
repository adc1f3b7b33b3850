"""Figures of the whole-body controller on the reference sim (seeded, randomised dynamics):
standing drift, vx / vy / ωz tracking, and the response to a sustained 50 N push at the hand.
Run: python benchmarks/wbc_tracking.py [--json docs/control/wbc_tracking.json]"""

from __future__ import annotations

import argparse

import numpy as np

from fwbc.control.wbc import WBCCommand, roll_pitch_from_quat_wxyz
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.episode import drive
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD


def run(seconds, u=(0.0, 0.0, 0.0), push=None, seed=0):
    cmd = lambda t: WBCCommand(base_vel_cmd=np.array(u, float), arm_q_target=HOME_ARM_Q_RAD)  # noqa: E731
    return drive(seconds, cmd, seed=seed, push_at=push)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0,1,2")
    add_json_arg(ap, "docs/control/wbc_tracking.json")
    a = ap.parse_args()
    figs = {}
    for seed in (int(x) for x in a.seeds.split(",")):
        p, q, _ = run(10.0, seed=seed)
        f = figs[f"seed_{seed}"] = {
            "stand_10s_height_drift_mm": 1000 * (p[-1, 2] - p[200, 2]),
            "stand_10s_xy_drift_mm": 1000 * np.linalg.norm(p[-1, :2] - p[0, :2]),
        }
        print(
            f"seed {seed}: stand 10 s: height drift (1–10 s) {1000 * (p[-1, 2] - p[200, 2]):+.1f} mm, "
            f"xy drift {1000 * np.linalg.norm(p[-1, :2] - p[0, :2]):.1f} mm"
        )
        _, _, v = run(4.0, (0.5, 0, 0), seed=seed)
        _, _, vy = run(4.0, (0, 0.3, 0), seed=seed)
        _, _, w = run(4.0, (0, 0, 0.5), seed=seed)
        f.update(
            vx_0p5_mps_measured=v[200:, 0].mean(),
            vy_0p3_mps_measured=vy[300:, 1].mean(),
            wz_0p5_radps_measured=w[200:, 5].mean(),
        )
        print(
            f"         vx 0.5 m/s -> {v[200:, 0].mean():.3f} m/s; vy 0.3 m/s -> {vy[300:, 1].mean():.3f} m/s; "
            f"wz 0.5 rad/s -> {w[200:, 5].mean():.3f} rad/s (means after 1–1.5 s)"
        )
        p, q, _ = run(4.0, push=lambda t: [50.0 if 1.0 <= t < 3.0 else 0.0, 0, 0], seed=seed)
        pitch = np.array([roll_pitch_from_quat_wxyz(x)[1] for x in q])
        f.update(
            push_50n_2s_base_drift_cm=100 * np.linalg.norm(p[599, :2] - p[199, :2]),
            push_50n_2s_max_pitch_change_deg=np.degrees(np.abs(pitch[200:600] - pitch[199]).max()),
            push_50n_2s_min_height_m=p[:, 2].min(),
        )
        print(
            f"         50 N push at E for 2 s: base drift {100 * np.linalg.norm(p[599, :2] - p[199, :2]):.1f} cm, "
            f"max pitch change {np.degrees(np.abs(pitch[200:600] - pitch[199]).max()):.2f} deg, "
            f"min height {p[:, 2].min():.3f} m"
        )
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
