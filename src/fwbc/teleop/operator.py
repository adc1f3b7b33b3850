"""Scripted hybrid position–force operator (the simulated teleoperator).

It acts like a policy: once per 15 Hz frame it returns one 16-D action (docs/dataset.md), which
the runtime executes exactly as it executes a policy's (`OperatorActor`). What it needs between
frames — holding a contact force — is done by the controller that executes the action: the force
intent f (N, in B) is written into the arm's joint targets as a *virtual target*,

    q_target = q_contact + Kp⁻¹ J(q_contact)ᵀ f,

so that the joint servos (stiffness Kp, `ServoGains.arm_kp_nm_per_rad`) press with f when the hand
is held at the contact pose (compliance-based imitation: the stiffness turns a position offset into
a force). A demonstration thus holds exactly what a policy can output; `force_intent` is logged as
metadata only. Being scripted, the operator reads privileged sim state (object poses).

Body support (the demonstrator's base correction under load) is not part of the action: it is the
`support` compensation mode (fwbc.compensation.support), applied at 200 Hz after the action, like the
learned compensation it is the target of.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fwbc.control.action import executed_action
from fwbc.control.wbc import WBC
from fwbc.robot.interface import POLICY_HZ, ProprioSample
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
class OperatorAction:
    action: np.ndarray  # (16,) float32, the dataset's `action` (what the runtime executes)
    phase: str
    force_intent_b: np.ndarray = field(default_factory=lambda: np.zeros(3))  # N, in B (metadata)


class Operator:
    drive_limit = np.array([0.45, 0.3, 0.5])
    ee_speed_limit_mps = 0.3
    joint_speed_limit_rps = 1.2
    ik_iterations = 8
    settled_tol_m = 0.01  # E within this of its target, ...
    settled_dq_radps = 0.15  # ... and every arm joint slower than this: the hand has arrived
    # the state machine's states (besides "start"): a handover evaluation names one of them
    states: tuple[str, ...] = ()

    def __init__(self, task: Task, wbc: WBC, force: bool = True):
        self.task = task
        self.wbc = wbc
        self.force = bool(force)  # False: the force intent is dropped from the action (a bench variant)
        self.state = "start"
        self.t_state = 0.0
        self.done = False
        # True while a policy drives and this operator only labels (DAgger): the robot is not where
        # the operator's own timing would have put it, so phases that a timer or its own approach
        # would end must end on where the robot is instead (WipeOperator)
        self.labelling = False
        self.kp = np.asarray(task.sim.cfg.gains.arm_kp_nm_per_rad, float)  # the task is set up on its sim first
        self._t_last: float | None = None
        self._last_ee: np.ndarray | None = None  # rate-limited E position target (m, in B)
        self._last_q: np.ndarray | None = None  # last arm target without the force offset (rad)

    # ---- state machine helpers
    def goto(self, state: str, t: float) -> None:
        if state not in self.states:
            raise ValueError(f"{type(self).__name__}: unknown state {state!r}; its states: {', '.join(self.states)}")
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

    # ---- arm
    def within_reach(self, pos_b: np.ndarray, max_reach_m: float) -> np.ndarray:
        """The E target pulled back along the line from the shoulder to at most `max_reach_m`, so the
        elbow stays bent: a straight arm is a singularity where a load along the arm makes no joint
        torque (the load is invisible to a sensorless estimator) and a force intent has no effect."""
        shoulder = self.wbc.shoulder_pos_b
        d = np.asarray(pos_b, float) - shoulder
        n = float(np.linalg.norm(d))
        return shoulder + d * (max_reach_m / n) if n > max_reach_m else np.asarray(pos_b, float)

    def hand_error_m(self, s: ProprioSample, ee_target_b: np.ndarray) -> float:
        """Distance (m) of the measured hand from `ee_target_b` (m, in B)."""
        ee_b = self.wbc.ee_pose_body(np.asarray(s.arm_q, float)).translation
        return float(np.linalg.norm(ee_b - np.asarray(ee_target_b, float)))

    def arm_settled(self, s: ProprioSample, ee_target_b: np.ndarray) -> bool:
        """The measured hand is at `ee_target_b` (m, in B) and the arm is still: a phase that waits for
        the hand ends on this, not on a timer (a still robot gives a policy no cue of elapsed time)."""
        near = self.hand_error_m(s, ee_target_b) < self.settled_tol_m
        return near and float(np.max(np.abs(s.arm_dq))) < self.settled_dq_radps

    def ee_world_to_body(self, sim: SimRobot, p_world: np.ndarray) -> np.ndarray:
        pos, rot = base_pose(sim)
        return rot.T @ (np.asarray(p_world) - pos)

    def act(self, t: float, s: ProprioSample, sim: SimRobot) -> OperatorAction:
        """The action of the 15 Hz frame at time t."""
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
    ) -> OperatorAction:
        """One frame's action: E-pose targets go through IK (rate-limited like a human hand, starting
        from where the arm is), joint targets are rate-limited, and the force intent is added as the
        virtual-target offset Kp⁻¹ Jᵀ f."""
        f = np.zeros(3) if force_b is None else np.asarray(force_b, float)
        dt = 1.0 / POLICY_HZ if self._t_last is None else max(s.t_s - self._t_last, 1.0 / sim.control_hz)
        self._t_last = s.t_s
        q_start = np.asarray(s.arm_q, float) if self._last_q is None else self._last_q
        if ee_pos_b is not None:
            if self._last_ee is None:
                self._last_ee = self.wbc.ee_pose_body(q_start).translation.copy()
            step = np.asarray(ee_pos_b, float) - self._last_ee
            n = float(np.linalg.norm(step))
            lim = self.ee_speed_limit_mps * dt
            self._last_ee = self._last_ee + (step if n <= lim else step * (lim / n))
            quat = QUAT_IDENTITY if ee_quat_b is None else ee_quat_b
            q_c = self.wbc.solve_arm_ik(q_start, self._last_ee, quat, iterations=self.ik_iterations)
        else:
            target = q_start if arm_q is None else np.asarray(arm_q, float)
            lim = self.joint_speed_limit_rps * dt
            q_c = q_start + np.clip(target - q_start, -lim, lim)
            self._last_ee = None
        self._last_q = q_c
        q_target = q_c
        if self.force and np.any(f):
            q_target = q_c + self.wbc.ee_force_to_torque(q_c, f) / self.kp
            lo, hi = self.wbc.arm_q_limits
            q_target = np.clip(q_target, lo, hi)
        a = executed_action(q_target, gripper, np.asarray(base_nom, float), self.wbc)
        return OperatorAction(a, phase, f if self.force else np.zeros(3))
