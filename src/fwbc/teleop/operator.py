"""Scripted hybrid position–force operator (the simulated teleoperator).

Like the paper's Pico operator it commands an end-effector pose target plus tangential and normal
force commands, applied as a feed-forward Jᵀf term and logged as `force_intent` (metadata only,
never a model input), and a base velocity command. Being scripted, it reads privileged sim state
(object poses, the true load on the arm).

Body support: when the arm is loaded (true external contact on the arm), a skilled operator
drives against the load so the body does not drift: u_exec = u_nom + r with
r = −c ⊙ [F_x, F_y, M_z/ℓ²] of the true body-frame load, c = R²/(4 k_v) — the velocity deficit the
wheel velocity servos develop under that load — bounded by ±`support_limit`. The difference
u_exec − u_nom is the compensation target of the generator (issue 6); it depends only on the body
load, so it is learnable from the estimated load.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fwbc.control.wbc import WBC, WBCCommand
from fwbc.robot.interface import ProprioSample
from fwbc.sim.robot_sim import SimRobot
from fwbc.sim.tasks.base import Task, base_pose, yaw_of

QUAT_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def quat_about_x(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


@dataclass
class OperatorOutput:
    cmd: WBCCommand  # what goes to the WBC; cmd.base_vel_cmd = u_exec
    base_cmd_nom: np.ndarray  # (3,) the task-level base command, before body support
    phase: str
    force_intent_b: np.ndarray = field(default_factory=lambda: np.zeros(3))  # N, in B


class Operator:
    support_limit = np.array([0.15, 0.1, 0.3])
    drive_limit = np.array([0.45, 0.3, 0.5])
    ee_speed_limit_mps = 0.3
    joint_speed_limit_rps = 1.2

    def __init__(self, task: Task, wbc: WBC):
        self.task = task
        self.wbc = wbc
        self.state = "start"
        self.t_state = 0.0
        self.done = False
        self._last_ee: np.ndarray | None = None
        self._last_q: np.ndarray | None = None
        lg = wbc.fig.legs
        kv = task.sim.cfg.gains.wheel_kv_nms_per_rad  # the task is set up on its sim first
        self.support_gain = lg.wheel_radius_m**2 / (4 * kv)  # m/s per N
        self.support_lever2 = wbc.half_track_m**2

    # ---- state machine helpers
    def goto(self, state: str, t: float) -> None:
        self.state, self.t_state = state, t

    def elapsed(self, t: float) -> float:
        return t - self.t_state

    # ---- base
    def drive_to(self, sim: SimRobot, xy_world: np.ndarray, yaw: float, gain: float = 1.2) -> tuple[np.ndarray, float]:
        """Base velocity (in B) toward a world pose, and the remaining distance."""
        pos, rot = base_pose(sim)
        err_w = np.array([xy_world[0] - pos[0], xy_world[1] - pos[1], 0.0])
        err_b = rot.T @ err_w
        yaw_err = float(np.arctan2(np.sin(yaw - yaw_of(rot)), np.cos(yaw - yaw_of(rot))))
        u = np.array([gain * err_b[0], gain * err_b[1], 1.5 * yaw_err])
        return np.clip(u, -self.drive_limit, self.drive_limit), float(np.hypot(*err_b[:2]) + 0.3 * abs(yaw_err))

    def body_support(self, sim: SimRobot) -> np.ndarray:
        gt = sim.ground_truth()
        if not gt.contact:
            return np.zeros(3)
        f, m = gt.wrench_body[:3], gt.wrench_body[3:]
        r = -self.support_gain * np.array([f[0], f[1], m[2] / self.support_lever2])
        return np.clip(r, -self.support_limit, self.support_limit)

    # ---- arm
    def ee_world_to_body(self, sim: SimRobot, p_world: np.ndarray) -> np.ndarray:
        pos, rot = base_pose(sim)
        return rot.T @ (np.asarray(p_world) - pos)

    def command(self, t: float, s: ProprioSample, sim: SimRobot) -> OperatorOutput:
        raise NotImplementedError

    def output(
        self,
        sim: SimRobot,
        s: ProprioSample,
        base_nom: np.ndarray,
        ee_pos_b=None,
        ee_quat_b=None,
        arm_q=None,
        gripper: float = 0.04,
        force_b: np.ndarray | None = None,
        phase: str = "free",
        support: bool = True,
    ) -> OperatorOutput:
        f = np.zeros(3) if force_b is None else np.asarray(force_b, float)
        tau_ff = self.wbc.ee_force_to_torque(s.arm_q, f)
        # a human operator's hand moves smoothly: rate-limit the targets (and start from where the arm is)
        dt = 1.0 / sim.control_hz
        if ee_pos_b is not None:
            if self._last_ee is None:
                self._last_ee = self.wbc.ee_pose_body(s.arm_q).translation.copy()
            step = np.asarray(ee_pos_b, float) - self._last_ee
            n = float(np.linalg.norm(step))
            lim = self.ee_speed_limit_mps * dt
            self._last_ee = self._last_ee + (step if n <= lim else step * (lim / n))
            ee_pos_b = self._last_ee.copy()
            self._last_q = None
        elif arm_q is not None:
            if self._last_q is None:
                self._last_q = np.asarray(s.arm_q, float).copy()
            lim = self.joint_speed_limit_rps * dt
            self._last_q = self._last_q + np.clip(np.asarray(arm_q, float) - self._last_q, -lim, lim)
            arm_q = self._last_q.copy()
            self._last_ee = None
        u_exec = base_nom + (self.body_support(sim) if support else 0.0)
        cmd = WBCCommand(
            base_vel_cmd=u_exec,
            ee_target_body=None
            if ee_pos_b is None
            else (np.asarray(ee_pos_b, float), QUAT_IDENTITY if ee_quat_b is None else ee_quat_b),
            arm_q_target=arm_q,
            arm_tau_ff=tau_ff,
            gripper_q_target=gripper,
        )
        return OperatorOutput(cmd, np.asarray(base_nom, float), phase, f)
