"""Estimator inputs, built the same way from a recorded stream (batch) and a live sample (streaming).

History expert (torque-and-motion history): [τ_meas of the *previous* tick, τ_cmd, q, q̇, gyro, acc]
of the arm/IMU (30). The measured torque enters one tick late so the expert predicts the free torque
from the past instead of echoing the current reading: a contact onset shows in its residual at
once, and only a sustained contact is absorbed — which is what the gate and the state expert are for.
(τ_cmd in a sample is already the previous tick's command.) At an episode start the previous
torque is taken to be the first reading.
State expert (no torque at all): [q, q̇, gravity direction in B, gyro, acc, leg q, q̈̂, τ_nom] (45).
It sees motion only, so a sustained contact cannot be absorbed into its free-motion prediction.
q̈̂ is a causal estimate of the joint acceleration: the 200 Hz difference of q̇ through a first-order
low-pass (`ACC_LPF_HZ`; the raw difference has ≈ 2.8 rad/s² of noise from the 0.01 rad/s q̇ noise).
τ_nom = RNEA(q, q̇, q̈̂) of the nominal arm model (the robot description, arm fixed to B) under the
apparent gravity −(accelerometer specific force) in B: gravity, Coriolis, inertial and
base-acceleration torques from the same state, a physics prior so the LSTM learns only what the
nominal model misses (friction, motor effects, mass errors, the filter's lag).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from fwbc.robot.description import ARM_JOINT_NAMES
from fwbc.robot.interface import CONTROL_DT_S, ProprioSample  # noqa: F401  (CONTROL_DT_S re-exported)
from fwbc.robot.pin_model import PinRobot

HIST_DIM = 30
STATE_DIM = 45
STATE_DQ_COLS = (6, 12)  # q̇ inside the state features (after q)
ACC_LPF_HZ = 15.0
ACC_LPF_BETA = float(np.exp(-2 * np.pi * ACC_LPF_HZ * CONTROL_DT_S))  # y_t = β y_(t−1) + (1 − β) x_t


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


def nominal_torque(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, acc_b: np.ndarray) -> np.ndarray:
    """RNEA(q, q̇, q̈) under apparent gravity −acc_b, for (6,) or (T, 6) inputs (N·m)."""
    model, data = _nominal_arm()
    q2, dq2, ddq2, a2 = (np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in (q, dq, ddq, acc_b))
    out = np.empty((len(q2), 6))
    for i in range(len(q2)):
        model.gravity.linear = -a2[i]
        out[i] = pin.rnea(model, data, q2[i], dq2[i], ddq2[i])
    return out if np.ndim(q) == 2 else out[0]


def accel_estimate(dq: np.ndarray) -> np.ndarray:
    """Causal q̈̂ (T, 6) of a q̇ sequence: low-passed 200 Hz difference, zero at the first tick
    (the same recursion as `accel_step`, which the streaming estimator runs)."""
    from scipy.signal import lfilter

    dq = np.asarray(dq, dtype=np.float64)
    raw = np.zeros_like(dq)
    raw[1:] = np.diff(dq, axis=0) / CONTROL_DT_S
    return lfilter([1 - ACC_LPF_BETA], [1.0, -ACC_LPF_BETA], raw, axis=0)


def accel_step(dq: np.ndarray, dq_prev: np.ndarray | None, ddq_prev: np.ndarray | None) -> np.ndarray:
    """One tick of `accel_estimate` (dq_prev None: the first tick)."""
    if dq_prev is None:
        return np.zeros(6)
    return ACC_LPF_BETA * ddq_prev + (1 - ACC_LPF_BETA) * (np.asarray(dq, dtype=np.float64) - dq_prev) / CONTROL_DT_S


def gravity_dir_b(quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity direction expressed in B (rows of R_WB ᵀ times −z), for (..., 4) quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=np.float64), -1, 0)
    # third row of R_WB (world z expressed in B) is [2(xz − wy), 2(yz + wx), 1 − 2(x² + y²)]
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def features_from_stream(st: dict[str, np.ndarray], delay_ticks: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(hist (T, 30), state (T, 45)) float32 from a stream dict (fwbc.data.stream.read_stream).
    The history expert's torque input is τ_meas `delay_ticks` ticks earlier (the first reading
    before that)."""
    tau = st["arm_tau_meas"]
    tau_prev = tau[np.maximum(np.arange(len(tau)) - delay_ticks, 0)]
    hist = np.concatenate(
        [tau_prev, st["arm_tau_cmd"], st["arm_q"], st["arm_dq"], st["imu_gyro"], st["imu_acc"]], axis=1
    )
    ddq = accel_estimate(st["arm_dq"])
    tau_nom = nominal_torque(st["arm_q"], st["arm_dq"], ddq, st["imu_acc"])
    state = np.concatenate(
        [
            st["arm_q"],
            st["arm_dq"],
            gravity_dir_b(st["imu_quat_wxyz"]),
            st["imu_gyro"],
            st["imu_acc"],
            st["leg_q"],
            ddq,
            tau_nom,
        ],
        axis=1,
    )
    return hist.astype(np.float32), state.astype(np.float32)


def features_from_sample(s: ProprioSample, tau_meas_prev: np.ndarray, ddq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One tick's (hist, state); `ddq` is this tick's `accel_step` output."""
    w, x, y, z = (float(v) for v in s.imu_quat_wxyz)
    g_b = (-2 * (x * z - w * y), -2 * (y * z + w * x), -(1 - 2 * (x * x + y * y)))  # as gravity_dir_b
    hist = np.concatenate([tau_meas_prev, s.arm_tau_cmd, s.arm_q, s.arm_dq, s.imu_gyro, s.imu_acc])
    tau_nom = nominal_torque(s.arm_q, s.arm_dq, ddq, s.imu_acc)
    state = np.concatenate([s.arm_q, s.arm_dq, g_b, s.imu_gyro, s.imu_acc, s.leg_q, ddq, tau_nom])
    return hist.astype(np.float32), state.astype(np.float32)


def free_motion_mask(
    st: dict[str, np.ndarray], dilate_ticks: int = 10, dilate_after_ticks: int | None = None
) -> np.ndarray:
    """Frames usable for fitting free-motion torque, from the recording's phase labels: phase 'free'
    and no held payload; every touch, transition, contact-hold and release frame is masked, and so are
    `dilate_ticks` before them and `dilate_after_ticks` (default: `dilate_ticks`) after them (the torque
    settles). The labels are the scripted operator's, and the
    scripts time touches by the simulator's ground-truth contact (`sim.ground_truth().contact`): a sim
    privilege. A real robot's labels come from the operator's own timeline, later and with missed
    short touches; the 50 ms dilation covers some of that, not all (docs/estimation.md)."""
    bad = (np.asarray(st["payload_kg"]) > 0) | (np.asarray(st["phase"]) != "free")
    after = dilate_ticks if dilate_after_ticks is None else dilate_after_ticks
    if (dilate_ticks > 0 or after > 0) and bad.any():
        # masked[t] = any bad frame in [t − after, t + dilate_ticks]; full convolution, sliced
        kernel = np.ones(dilate_ticks + after + 1)
        bad = np.convolve(bad.astype(float), kernel, mode="full")[dilate_ticks : dilate_ticks + len(bad)] > 0
    return ~bad
