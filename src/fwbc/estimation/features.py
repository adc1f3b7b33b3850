"""Estimator inputs, built the same way from a recorded stream (batch) and a live sample (streaming).

History expert (torque-and-motion history): [τ_meas of the *previous* tick, τ_cmd, q, q̇, gyro, acc]
of the arm/IMU (30). The measured torque enters one tick late so the expert predicts the free torque
from the past instead of echoing the current reading: a contact onset shows in its residual at
once, and only a sustained contact is absorbed — which is what the gate and the state expert are for.
(τ_cmd in a sample is already the previous tick's command.) At an episode start the previous
torque is taken to be the first reading.
State expert (no torque at all): [q, q̇, gravity direction in B, gyro, acc, leg q] (33). It sees
motion only, so a sustained contact cannot be absorbed into its free-motion prediction.
"""

from __future__ import annotations

import numpy as np

from fwbc.robot.interface import ProprioSample

HIST_DIM = 30
STATE_DIM = 33


def gravity_dir_b(quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity direction expressed in B (rows of R_WB ᵀ times −z), for (..., 4) quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=np.float64), -1, 0)
    # third row of R_WB (world z expressed in B) is [2(xz − wy), 2(yz + wx), 1 − 2(x² + y²)]
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def features_from_stream(st: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(hist (T, 30), state (T, 33)) float32 from a stream dict (fwbc.data.stream.read_stream)."""
    tau_prev = np.vstack([st["arm_tau_meas"][:1], st["arm_tau_meas"][:-1]])
    hist = np.concatenate(
        [tau_prev, st["arm_tau_cmd"], st["arm_q"], st["arm_dq"], st["imu_gyro"], st["imu_acc"]], axis=1
    )
    state = np.concatenate(
        [st["arm_q"], st["arm_dq"], gravity_dir_b(st["imu_quat_wxyz"]), st["imu_gyro"], st["imu_acc"], st["leg_q"]],
        axis=1,
    )
    return hist.astype(np.float32), state.astype(np.float32)


def features_from_sample(s: ProprioSample, tau_meas_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, x, y, z = (float(v) for v in s.imu_quat_wxyz)
    g_b = (-2 * (x * z - w * y), -2 * (y * z + w * x), -(1 - 2 * (x * x + y * y)))  # as gravity_dir_b
    hist = np.concatenate([tau_meas_prev, s.arm_tau_cmd, s.arm_q, s.arm_dq, s.imu_gyro, s.imu_acc])
    state = np.concatenate([s.arm_q, s.arm_dq, g_b, s.imu_gyro, s.imu_acc, s.leg_q])
    return hist.astype(np.float32), state.astype(np.float32)


def free_motion_mask(st: dict[str, np.ndarray], dilate_ticks: int = 10) -> np.ndarray:
    """Frames usable for fitting free-motion torque, from the operator's labels only (as on the real
    robot, no ground truth): phase 'free' and no held payload; every touch, transition, contact-hold
    and release frame is masked, and so are `dilate_ticks` around them (the torque settles)."""
    bad = (np.asarray(st["payload_kg"]) > 0) | (np.asarray(st["phase"]) != "free")
    if dilate_ticks > 0 and bad.any():
        kernel = np.ones(2 * dilate_ticks + 1)
        bad = np.convolve(bad.astype(float), kernel, mode="same") > 0
    return ~bad
