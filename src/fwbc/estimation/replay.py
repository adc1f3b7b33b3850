"""Replay a recorded 200 Hz stream as the live `ProprioSample`s the estimators consume."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from fwbc.robot.interface import ProprioSample

SAMPLE_FIELDS = (
    "arm_q",
    "arm_dq",
    "arm_tau_meas",
    "arm_tau_cmd",
    "leg_q",
    "leg_dq",
    "leg_tau_meas",
    "steer_q",
    "wheel_dq",
    "imu_quat_wxyz",
    "imu_gyro",
    "imu_acc",
)


def samples_from_stream(st: dict[str, np.ndarray]) -> Iterator[ProprioSample]:
    for i in range(len(st["t_s"])):
        yield ProprioSample(
            t_s=float(st["t_s"][i]), gripper_q=float(st["gripper_q"][i]), **{f: st[f][i] for f in SAMPLE_FIELDS}
        )
