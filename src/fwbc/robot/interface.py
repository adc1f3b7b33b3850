"""The one interface between fwbc and a robot: the sim implements it today, a real driver later.

A robot is stepped at 200 Hz: `write(JointCommand)` hands the joint drivers their set-points
(the drivers run their own PD at a higher rate), `step()` advances to the next tick and returns
the proprioception sample of that tick. Nothing here is sim-specific; ground truth is not part
of this interface (the sim offers it separately).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np

# the rates of the interface (DESIGN.md §3), defined here only
CONTROL_HZ = 200  # proprioception, estimator, compensation, WBC
CONTROL_DT_S = 1.0 / CONTROL_HZ
POLICY_HZ = 15  # policy actions and dataset frames


@dataclass
class ProprioSample:
    """What the robot's own sensors report at one 200 Hz tick (arrays are float64)."""

    t_s: float
    arm_q: np.ndarray  # (6,) rad
    arm_dq: np.ndarray  # (6,) rad/s
    arm_tau_meas: np.ndarray  # (6,) N·m, current-sensor reading (not the true joint torque)
    arm_tau_cmd: np.ndarray  # (6,) N·m, torque command in force while this sample was taken (the previous tick's)
    gripper_q: float  # m, one finger's stroke (0 = closed)
    leg_q: np.ndarray  # (12,) rad, FL FR RL RR × (ab/ad, hip, knee)
    leg_dq: np.ndarray  # (12,) rad/s
    leg_tau_meas: np.ndarray  # (12,) N·m
    steer_q: np.ndarray  # (4,) rad, steering joints above the wheels, FL FR RL RR
    wheel_dq: np.ndarray  # (4,) rad/s, FL FR RL RR
    imu_quat_wxyz: np.ndarray  # (4,) orientation of B in the world (filter output)
    imu_gyro: np.ndarray  # (3,) rad/s, in B
    imu_acc: np.ndarray  # (3,) m/s², specific force in B

    def validate(self) -> None:
        """Raise ValueError naming the first non-finite or mis-shaped field."""
        shapes = {
            "arm_q": 6,
            "arm_dq": 6,
            "arm_tau_meas": 6,
            "arm_tau_cmd": 6,
            "leg_q": 12,
            "leg_dq": 12,
            "leg_tau_meas": 12,
            "steer_q": 4,
            "wheel_dq": 4,
            "imu_quat_wxyz": 4,
            "imu_gyro": 3,
            "imu_acc": 3,
        }
        for f in fields(self):
            v = np.asarray(getattr(self, f.name), dtype=float)
            if f.name in shapes and v.shape != (shapes[f.name],):
                raise ValueError(f"ProprioSample.{f.name}: shape {v.shape}, expected ({shapes[f.name]},)")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"ProprioSample.{f.name} is not finite: {v}")


@dataclass
class JointCommand:
    """Set-points for the joint drivers at one tick (driver PD gains are configured on the robot)."""

    arm_q_des: np.ndarray  # (6,) rad
    arm_dq_des: np.ndarray  # (6,) rad/s
    arm_tau_ff: np.ndarray  # (6,) N·m
    leg_q_des: np.ndarray  # (12,) rad
    leg_tau_ff: np.ndarray  # (12,) N·m
    steer_q_des: np.ndarray  # (4,) rad
    wheel_dq_des: np.ndarray  # (4,) rad/s
    gripper_q_des: float  # m, one finger's stroke (0 = closed)


class Robot(Protocol):
    control_hz: int

    def reset(self, seed: int | None = None) -> ProprioSample: ...

    def write(self, cmd: JointCommand) -> None: ...

    def step(self) -> ProprioSample: ...
