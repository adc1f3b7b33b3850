"""Figures of the whole-body controller on the reference sim (seeded, randomised dynamics):
standing drift, vx / vy / ωz tracking, and the response to a sustained 50 N push at the hand."""

from __future__ import annotations

import numpy as np

from fwbc.control.wbc import WBCCommand, roll_pitch_from_quat_wxyz
from fwbc.runtime.episode import drive
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD


def run(seconds, u=(0.0, 0.0, 0.0), push=None, seed=0):
    cmd = lambda t: WBCCommand(base_vel_cmd=np.array(u, float), arm_q_target=HOME_ARM_Q_RAD)  # noqa: E731
    return drive(seconds, cmd, seed=seed, push_at=push)


def main() -> None:
    for seed in (0, 1, 2):
        p, q, _ = run(10.0, seed=seed)
        print(
            f"seed {seed}: stand 10 s: height drift (1–10 s) {1000 * (p[-1, 2] - p[200, 2]):+.1f} mm, "
            f"xy drift {1000 * np.linalg.norm(p[-1, :2] - p[0, :2]):.1f} mm"
        )
        _, _, v = run(4.0, (0.5, 0, 0), seed=seed)
        _, _, vy = run(4.0, (0, 0.3, 0), seed=seed)
        _, _, w = run(4.0, (0, 0, 0.5), seed=seed)
        print(
            f"         vx 0.5 m/s -> {v[200:, 0].mean():.3f} m/s; vy 0.3 m/s -> {vy[300:, 1].mean():.3f} m/s; "
            f"wz 0.5 rad/s -> {w[200:, 5].mean():.3f} rad/s (means after 1–1.5 s)"
        )
        p, q, _ = run(4.0, push=lambda t: [50.0 if 1.0 <= t < 3.0 else 0.0, 0, 0], seed=seed)
        pitch = np.array([roll_pitch_from_quat_wxyz(x)[1] for x in q])
        print(
            f"         50 N push at E for 2 s: base drift {100 * np.linalg.norm(p[599, :2] - p[199, :2]):.1f} cm, "
            f"max pitch change {np.degrees(np.abs(pitch[200:600] - pitch[199]).max()):.2f} deg, "
            f"min height {p[:, 2].min():.3f} m"
        )


if __name__ == "__main__":
    main()
