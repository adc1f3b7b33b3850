"""Estimator inputs, built the same way from a recorded stream (batch) and a live sample (streaming).

History expert (torque-and-motion history): [τ_meas of the *previous* tick, τ_cmd, q, q̇, gyro, acc]
of the arm/IMU (30). The measured torque enters one tick late so the expert predicts the free torque
from the past instead of echoing the current reading: a contact onset shows in its residual at
once, and only a sustained contact is absorbed — which is what the gate and the state expert are for.
(τ_cmd in a sample is already the previous tick's command.) At an episode start the previous
torque is taken to be the first reading.
State expert (no torque at all): [q, q̇, gravity direction in B, gyro, acc, leg q, τ_nom] (39). It
sees motion only, so a sustained contact cannot be absorbed into its free-motion prediction.
τ_nom = RNEA(q, q̇, q̈ = 0) of the nominal arm model (the robot description, arm fixed to B) under the
apparent gravity −(accelerometer specific force) in B: gravity, Coriolis and base-acceleration
torques from the same state, a physics prior so the LSTM learns only what the nominal model misses
(friction, motor effects, mass errors, inertial terms).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from fwbc.robot.description import ARM_JOINT_NAMES
from fwbc.robot.interface import ProprioSample
from fwbc.robot.pin_model import PinRobot

HIST_DIM = 30
STATE_DIM = 39


def arm_model() -> tuple[pin.Model, pin.Data]:
    """The arm fixed to B: every other joint locked at its neutral / nominal value."""
    full = PinRobot.build().model
    keep = {full.getJointId(n) for n in ARM_JOINT_NAMES}
    lock = [j for j in range(1, full.njoints) if j not in keep]
    q_ref = pin.neutral(full)
    q_ref[full.joints[full.getJointId("gripper_left")].idx_q] = 0.02
    q_ref[full.joints[full.getJointId("gripper_right")].idx_q] = 0.02
    reduced = pin.buildReducedModel(full, lock, q_ref)
    return reduced, reduced.createData()


@lru_cache(maxsize=1)
def _nominal_arm() -> tuple[pin.Model, pin.Data]:
    return arm_model()


def nominal_torque(q: np.ndarray, dq: np.ndarray, acc_b: np.ndarray) -> np.ndarray:
    """RNEA(q, q̇, 0) under apparent gravity −acc_b, for (6,) or (T, 6) inputs (N·m)."""
    model, data = _nominal_arm()
    q2, dq2, a2 = (np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in (q, dq, acc_b))
    out = np.empty((len(q2), 6))
    zero = np.zeros(6)
    for i in range(len(q2)):
        model.gravity.linear = -a2[i]
        out[i] = pin.rnea(model, data, q2[i], dq2[i], zero)
    return out if np.ndim(q) == 2 else out[0]


def gravity_dir_b(quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity direction expressed in B (rows of R_WB ᵀ times −z), for (..., 4) quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=np.float64), -1, 0)
    # third row of R_WB (world z expressed in B) is [2(xz − wy), 2(yz + wx), 1 − 2(x² + y²)]
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def features_from_stream(st: dict[str, np.ndarray], delay_ticks: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(hist (T, 30), state (T, 39)) float32 from a stream dict (fwbc.data.stream.read_stream).
    The history expert's torque input is τ_meas `delay_ticks` ticks earlier (the first reading
    before that)."""
    tau = st["arm_tau_meas"]
    tau_prev = tau[np.maximum(np.arange(len(tau)) - delay_ticks, 0)]
    hist = np.concatenate(
        [tau_prev, st["arm_tau_cmd"], st["arm_q"], st["arm_dq"], st["imu_gyro"], st["imu_acc"]], axis=1
    )
    tau_nom = nominal_torque(st["arm_q"], st["arm_dq"], st["imu_acc"])
    state = np.concatenate(
        [
            st["arm_q"],
            st["arm_dq"],
            gravity_dir_b(st["imu_quat_wxyz"]),
            st["imu_gyro"],
            st["imu_acc"],
            st["leg_q"],
            tau_nom,
        ],
        axis=1,
    )
    return hist.astype(np.float32), state.astype(np.float32)


def features_from_sample(s: ProprioSample, tau_meas_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, x, y, z = (float(v) for v in s.imu_quat_wxyz)
    g_b = (-2 * (x * z - w * y), -2 * (y * z + w * x), -(1 - 2 * (x * x + y * y)))  # as gravity_dir_b
    hist = np.concatenate([tau_meas_prev, s.arm_tau_cmd, s.arm_q, s.arm_dq, s.imu_gyro, s.imu_acc])
    tau_nom = nominal_torque(s.arm_q, s.arm_dq, s.imu_acc)
    state = np.concatenate([s.arm_q, s.arm_dq, g_b, s.imu_gyro, s.imu_acc, s.leg_q, tau_nom])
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
