"""Whole-body controller: base velocity + arm targets → joint driver set-points, at 200 Hz.

- Legs: posture servo. Each leg's hip→wheel extension is set from the body height, plus a pitch
  and roll correction from the IMU (PD on attitude, a fraction of the full geometric correction so
  the body stays compliant), solved in closed form; the feed-forward is the leg rows of
  g(q) − Σ J_wheelᵀ λ with the support forces λ split front/rear by the COM (Pinocchio).
- Wheels: swerve. Each leg has a steering joint above its wheel (docs/robot.md: a skid-steered
  0.63 m × 0.30 m footprint scrubs and cannot turn in place or track vy); steer angles and wheel
  speeds come from (vx, vy, ωz) with a PI loop on the gyro yaw rate. Commanded still for 0.5 s,
  the modules park straight ahead (yaw corrections by wheel-speed difference). Optional odometry
  velocity hold (`odometry_hold_ki_per_s`): the integral of commanded minus wheel-odometry twist.
- Arm: joint servo with gravity feed-forward from the nominal Pinocchio model (with the IMU's
  base orientation). No gravcomp in the physics: the base feels every arm load. Optional E-pose
  targets (in B) go through damped-least-squares IK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from fwbc.robot.description import (
    ARM_JOINT_NAMES,
    LEG_JOINT_NAMES,
    LEG_NAMES,
    STEER_JOINT_NAMES,
    RobotFigures,
    leg_signs,
)
from fwbc.robot.interface import CONTROL_DT_S, JointCommand, ProprioSample
from fwbc.robot.kinematics import leg_ik_sagittal
from fwbc.robot.pin_model import PinRobot, quat_wxyz_to_xyzw

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class WBCConfig:
    vx_limit_mps: float = 1.0
    vy_limit_mps: float = 0.5
    wz_limit_rps: float = 1.5
    # the executed base command changes by at most this × 5 ms per tick (m/s², m/s², rad/s²): vx at
    # about the traction limit μ g (μ 0.8); above every scripted demonstration's steps, so demonstrations
    # are unchanged (`benchmarks/base_command_steps.py`), while a policy's jump at a chunk switch is ramped
    base_accel_limit: tuple[float, float, float] = (8.0, 6.0, 8.0)
    attitude_kp: float = 0.5  # fraction of the geometric leg-length correction per rad of tilt
    attitude_kd_s: float = 0.03
    max_extension_change_m: float = 0.06
    steer_hold_speed_mps: float = 0.01
    # below the hold speed the modules park straight ahead after this long (as swerve firmware does);
    # a load along x then meets only the proportional wheel-velocity servos: the body creeps (docs/sim.md)
    steer_park_after_s: float = 0.5
    steer_park_speed_mps: float = 0.002  # "commanded still": a positioning command above this is not
    yaw_rate_kp: float = 1.0
    yaw_rate_ki_per_s: float = 3.0
    yaw_integral_limit_rps: float = 1.0
    ik_damping: float = 0.05
    ik_iterations: int = 3
    # odometry velocity hold (off at 0): integrates the body twist commanded minus the twist the
    # wheel encoders and steer angles measure, and adds it to the command — a non-force baseline that
    # removes the wheel servos' steady-state speed deficit under load (docs/compensation.md)
    odometry_hold_ki_per_s: float = 0.0
    odometry_hold_limit: tuple[float, float, float] = (0.15, 0.1, 0.0)  # m/s, m/s, rad/s (yaw: the gyro PI holds it)


@dataclass
class WBCCommand:
    """What the policy / operator asks of the whole body at one 200 Hz tick."""

    base_vel_cmd: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (vx m/s, vy m/s, ωz rad/s) in B
    arm_q_target: np.ndarray | None = None  # (6,) rad
    ee_target_body: tuple[np.ndarray, np.ndarray] | None = None  # (pos (3,) m, quat wxyz (4,)) of E in B
    arm_tau_ff: np.ndarray = field(default_factory=lambda: np.zeros(6))  # N·m, e.g. an operator's Jᵀf
    gripper_q_target: float = 0.04  # m, one finger's stroke (0 = closed)
    body_height_m: float | None = None

    def validate(self) -> None:
        # one sum is finite iff every element is (NaN and ±inf propagate); name the field on failure
        parts = [self.base_vel_cmd, self.arm_tau_ff, [self.gripper_q_target]]
        if self.arm_q_target is not None:
            parts.append(self.arm_q_target)
        if self.ee_target_body is not None:
            parts.extend(self.ee_target_body)
        if math.isfinite(sum(_sq(p) for p in parts)):
            return
        for name in ("base_vel_cmd", "arm_q_target", "arm_tau_ff", "gripper_q_target", "ee_target_body"):
            v = getattr(self, name)
            items = v if name == "ee_target_body" else [v]
            if v is not None and not all(np.all(np.isfinite(np.asarray(x, float))) for x in items):
                raise ValueError(f"WBCCommand.{name} is not finite: {v}")
        # all finite, only the sum overflowed: huge values are clipped downstream


def _sq(v) -> float:
    """Σ v² — finite iff every element is finite (NaN/inf propagate); a cheap 200 Hz check."""
    a = np.asarray(v, dtype=float).ravel()
    return float(a @ a)


def roll_pitch_from_quat_wxyz(q) -> tuple[float, float]:
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(min(max(2 * (w * y - z * x), -1.0), 1.0))
    return roll, pitch


class WBC:
    def __init__(
        self, config: WBCConfig | None = None, figures: RobotFigures | None = None, pin_robot: PinRobot | None = None
    ):
        self.cfg = config or WBCConfig()
        self.fig = figures or RobotFigures()
        self.pr = pin_robot or PinRobot.build(self.fig)
        mdl = self.pr.model
        self._q = pin.neutral(mdl)
        self._q_arm = np.array([self.pr.joint_q_index(n) for n in ARM_JOINT_NAMES])
        self._q_leg = np.array([self.pr.joint_q_index(n) for n in LEG_JOINT_NAMES])
        self._v_arm = self.pr.arm_v_idx
        self._v_leg = np.array([self.pr.joint_v_index(n) for n in LEG_JOINT_NAMES])
        self._q_steer = np.array([self.pr.joint_q_index(n) for n in STEER_JOINT_NAMES])
        self._q_grip = np.array([self.pr.joint_q_index(n) for n in ("gripper_left", "gripper_right")])
        lg = self.fig.legs
        self.half_track_m = lg.hip_y_m + lg.abad_offset_y_m + lg.wheel_offset_y_m
        self.leg_xy = np.array([[s[0] * lg.hip_x_m, s[1] * self.half_track_m] for s in map(leg_signs, LEG_NAMES)])
        self._ik_q = pin.neutral(mdl)
        pin.forwardKinematics(mdl, self.pr.data, self._ik_q)
        # the shoulder-pitch axis's origin in B (it does not move with the arm): the centre of the reach
        self.shoulder_pos_b = self.pr.data.oMi[mdl.getJointId(ARM_JOINT_NAMES[1])].translation.copy()
        self._weight_n = pin.computeTotalMass(mdl) * GRAVITY_MPS2
        self._leg_xy_list = self.leg_xy.tolist()
        self._base_limits_list = self.base_limits.tolist()
        self._base_step_list = [a * CONTROL_DT_S for a in self.cfg.base_accel_limit]
        # wheel ground velocities (vx_i, vy_i) = A (vx, vy, ωz); odometry is its least-squares inverse
        a = np.zeros((8, 3))
        for i, (x_i, y_i) in enumerate(self.leg_xy):
            a[2 * i] = [1.0, 0.0, -y_i]
            a[2 * i + 1] = [0.0, 1.0, x_i]
        self._odom_pinv = np.linalg.pinv(a)
        self._jac_buf = np.zeros((4, mdl.nv))  # base at identity: E placement relative to B
        self.reset()

    def reset(self) -> None:
        self._yaw_int = 0.0
        self.last_exec = np.zeros(3)
        self._arm_q_target = None
        self._steer_hold = [0.0] * 4
        self._still_s = 0.0
        self._odom_int = np.zeros(3)

    def clip_base_command(self, u: np.ndarray) -> np.ndarray:
        lim = np.array([self.cfg.vx_limit_mps, self.cfg.vy_limit_mps, self.cfg.wz_limit_rps])
        return np.clip(np.asarray(u, float), -lim, lim)

    @property
    def arm_q_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) arm joint limits of the model (rad)."""
        mdl = self.pr.model
        return mdl.lowerPositionLimit[self._q_arm].copy(), mdl.upperPositionLimit[self._q_arm].copy()

    @property
    def base_limits(self) -> np.ndarray:
        return np.array([self.cfg.vx_limit_mps, self.cfg.vy_limit_mps, self.cfg.wz_limit_rps])

    def step(self, s: ProprioSample, cmd: WBCCommand) -> JointCommand:
        cmd.validate()
        cfg, fig, lg = self.cfg, self.fig, self.fig.legs
        dt = CONTROL_DT_S
        # ---- state for the nominal model (base position is irrelevant for g and J)
        q = self._q
        q[3:7] = quat_wxyz_to_xyzw(s.imu_quat_wxyz)
        q[self._q_leg] = s.leg_q
        q[self._q_arm] = s.arm_q
        q[self._q_steer] = s.steer_q
        q[self._q_grip] = s.gripper_q
        mdl, data = self.pr.model, self.pr.data
        g = pin.computeGeneralizedGravity(mdl, data, q)
        pin.computeJointJacobians(mdl, data, q)
        com = pin.centerOfMass(mdl, data, q, False)

        # ---- legs: posture servo (scalar math: this is the 200 Hz hot path)
        roll, pitch = roll_pitch_from_quat_wxyz(s.imu_quat_wxyz)
        gx, gy, gz = s.imu_gyro.tolist()
        u_pitch = cfg.attitude_kp * pitch + cfg.attitude_kd_s * gy
        u_roll = cfg.attitude_kp * roll + cfg.attitude_kd_s * gx
        base_ext = (cmd.body_height_m or fig.nominal_base_height_m) - lg.wheel_radius_m
        leg_q_des = [0.0] * 12
        lim = cfg.max_extension_change_m
        for i, (x_i, y_i) in enumerate(self._leg_xy_list):
            dext = min(max(x_i * u_pitch - y_i * u_roll, -lim), lim)
            hip, knee = leg_ik_sagittal(0.0, -(base_ext + dext), lg.thigh_m, lg.shank_m)
            leg_q_des[3 * i + 1], leg_q_des[3 * i + 2] = hip, knee
        # support forces split front/rear by the COM position in B (COM in world minus base, rotated)
        rot = pin.Quaternion(*s.imu_quat_wxyz).toRotationMatrix()
        com_x_b = float(rot[:, 0] @ com)  # base at the origin in this model
        frac_front = min(max((com_x_b + lg.hip_x_m) / (2 * lg.hip_x_m), 0.1), 0.9)
        tau_leg_ff = g[self._v_leg]
        support = self._jac_buf
        for i, jid in enumerate(self.pr.wheel_joint_ids):
            lam = self._weight_n * (frac_front if i < 2 else 1 - frac_front) / 2
            support[i] = pin.getJointJacobian(mdl, data, jid, pin.LOCAL_WORLD_ALIGNED)[2] * lam
        tau_leg_ff = tau_leg_ff - support.sum(axis=0)[self._v_leg]

        # ---- wheels: swerve (steer + drive) with yaw-rate PI on the gyro
        lim3 = self._base_limits_list
        ux, uy, uz = (
            min(max(float(v), -m, p - d), m, p + d)  # inside the limits, and at most d from the last tick's
            for v, m, p, d in zip(cmd.base_vel_cmd, lim3, self.last_exec.tolist(), self._base_step_list, strict=True)
        )
        self.last_exec = np.array([ux, uy, uz])
        if cfg.odometry_hold_ki_per_s > 0:
            ux, uy, uz = self._odometry_hold(s, ux, uy, uz, dt)
        err = uz - gz
        ilim = cfg.yaw_integral_limit_rps
        self._yaw_int = min(max(self._yaw_int + cfg.yaw_rate_ki_per_s * err * dt, -ilim), ilim)
        wz = uz + cfg.yaw_rate_kp * err + self._yaw_int
        moving = math.hypot(ux, uy) + abs(uz) * self.half_track_m > cfg.steer_park_speed_mps
        self._still_s = 0.0 if moving else self._still_s + dt
        if self._still_s > cfg.steer_park_after_s:  # parked straight: yaw corrections by wheel-speed difference
            self._steer_hold = [0.0] * 4
            r = self.fig.legs.wheel_radius_m
            steer_q_des = np.zeros(4)
            wheel = np.array(
                [
                    (ux - wz * y_i) / r * max(math.cos(q_i), 0.0)
                    for (_, y_i), q_i in zip(self._leg_xy_list, s.steer_q.tolist(), strict=True)
                ]
            )
        else:
            steer_q_des, wheel = self.swerve(ux, uy, wz, s.steer_q)
        # ---- arm: joint servo + gravity feed-forward
        if cmd.ee_target_body is not None:
            start = self._arm_q_target if self._arm_q_target is not None else s.arm_q
            arm_q_des = self.solve_arm_ik(start, *cmd.ee_target_body)
        elif cmd.arm_q_target is not None:
            arm_q_des = np.asarray(cmd.arm_q_target, float)
        else:
            arm_q_des = self._arm_q_target if self._arm_q_target is not None else s.arm_q.copy()
        self._arm_q_target = arm_q_des
        tau_arm_ff = g[self._v_arm] + np.asarray(cmd.arm_tau_ff, float)
        return JointCommand(
            arm_q_des=arm_q_des,
            arm_dq_des=np.zeros(6),
            arm_tau_ff=tau_arm_ff,
            leg_q_des=np.array(leg_q_des),
            leg_tau_ff=tau_leg_ff,
            steer_q_des=steer_q_des,
            wheel_dq_des=wheel,
            gripper_q_des=min(max(float(cmd.gripper_q_target), 0.0), fig.arm.finger_stroke_m),
        )

    def odometry_twist(self, s: ProprioSample) -> np.ndarray:
        """The body twist (vx, vy, ωz) in B that the wheel speeds and steer angles measure."""
        r = self.fig.legs.wheel_radius_m
        v = np.empty(8)
        v[0::2] = r * s.wheel_dq * np.cos(s.steer_q)
        v[1::2] = r * s.wheel_dq * np.sin(s.steer_q)
        return self._odom_pinv @ v

    def _odometry_hold(self, s: ProprioSample, ux: float, uy: float, uz: float, dt: float):
        err = np.array([ux, uy, uz]) - self.odometry_twist(s)
        lim = np.asarray(self.cfg.odometry_hold_limit)
        self._odom_int = np.clip(self._odom_int + self.cfg.odometry_hold_ki_per_s * err * dt, -lim, lim)
        return (float(v) for v in np.array([ux, uy, uz]) + self._odom_int)

    def swerve(self, vx: float, vy: float, wz: float, steer_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steer angles (rad) and wheel speeds (rad/s) that realise the body twist (vx, vy, ωz).

        Each wheel's ground velocity is v + ω × p_i; its steer angle is that direction (or the
        opposite one with the wheel reversed); below a small speed the steer angle is held. The wheel
        speed is scaled by cos(steer error) so a wheel does not drive while still turning.
        """
        r = self.fig.legs.wheel_radius_m
        smax = self.fig.legs.steer_range_rad[1]
        targets, speeds = [0.0] * 4, [0.0] * 4
        for i, ((x_i, y_i), q_i) in enumerate(zip(self._leg_xy_list, steer_q.tolist(), strict=True)):
            vxi, vyi = vx - wz * y_i, vy + wz * x_i
            speed = math.hypot(vxi, vyi)
            heading = math.atan2(vyi, vxi) if speed > self.cfg.steer_hold_speed_mps else self._steer_hold[i]
            self._steer_hold[i] = heading
            # the wheel can point along its velocity or against it (driving backwards): take the
            # candidate nearest the current steer angle, so a ±90° command never flip-flops
            best, sign = heading, 1.0
            for cand, sg in ((heading - math.pi, -1.0), (heading + math.pi, -1.0)):
                if abs(cand) <= smax and (abs(cand - q_i) < abs(best - q_i) or abs(best) > smax):
                    best, sign = cand, sg
            targets[i] = best
            speeds[i] = sign * speed * max(math.cos(best - q_i), 0.0) / r
        return np.array(targets), np.array(speeds)

    def solve_arm_ik(
        self, arm_q_start: np.ndarray, pos_b: np.ndarray, quat_wxyz_b: np.ndarray, iterations: int | None = None
    ) -> np.ndarray:
        """Damped least-squares IK for E in B (base at identity), warm-started."""
        mdl, data, cfg = self.pr.model, self.pr.data, self.cfg
        q = self._ik_q
        q[self._q_arm] = arm_q_start
        target = pin.SE3(pin.Quaternion(*quat_wxyz_b).toRotationMatrix(), np.asarray(pos_b, float))
        fid = self.pr.ee_frame_id
        lo, hi = mdl.lowerPositionLimit[self._q_arm], mdl.upperPositionLimit[self._q_arm]
        for _ in range(cfg.ik_iterations if iterations is None else iterations):
            pin.framesForwardKinematics(mdl, data, q)
            err = pin.log6(data.oMf[fid].actInv(target)).vector
            jac = pin.computeFrameJacobian(mdl, data, q, fid, pin.LOCAL)[:, self._v_arm]
            dq = jac.T @ np.linalg.solve(jac @ jac.T + cfg.ik_damping**2 * np.eye(6), err)
            q[self._q_arm] = np.clip(q[self._q_arm] + dq, lo, hi)
        return q[self._q_arm].copy()

    def ee_force_to_torque(self, arm_q: np.ndarray, force_b_n: np.ndarray) -> np.ndarray:
        """Arm torques Jᵀf that make E push with `force_b_n` (in B) on the environment."""
        if not np.any(force_b_n):
            return np.zeros(6)
        q = self._ik_q
        q[self._q_arm] = arm_q
        pin.computeJointJacobians(self.pr.model, self.pr.data, q)
        pin.updateFramePlacements(self.pr.model, self.pr.data)
        jac = pin.getFrameJacobian(self.pr.model, self.pr.data, self.pr.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return jac[:3, self._v_arm].T @ np.asarray(force_b_n, float)

    def ee_pose_body(self, arm_q: np.ndarray) -> pin.SE3:
        q = self._ik_q
        q[self._q_arm] = arm_q
        pin.framesForwardKinematics(self.pr.model, self.pr.data, q)
        return self.pr.data.oMf[self.pr.ee_frame_id].copy()

    def ee_positions_body(self, arm_q: np.ndarray) -> np.ndarray:
        """E positions in B (m) of arm joint vectors (…, 6) → (…, 3), e.g. a chunk's targets."""
        q = np.asarray(arm_q, float)
        flat = q.reshape(-1, 6)
        return np.array([self.ee_pose_body(x).translation for x in flat]).reshape(*q.shape[:-1], 3)

    def ee_positions_world(self, arm_q: np.ndarray, base_pos_m: np.ndarray, base_quat_wxyz: np.ndarray) -> np.ndarray:
        """E positions in the world (m), (N, 3): the FK in B of (N, 6) arm joints placed by the base
        poses (N, 3) and (N, 4) wxyz — e.g. a stream's measured joints and true base pose."""
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_quat(np.asarray(base_quat_wxyz, float).reshape(-1, 4), scalar_first=True)
        return np.asarray(base_pos_m, float).reshape(-1, 3) + rot.apply(self.ee_positions_body(arm_q).reshape(-1, 3))
