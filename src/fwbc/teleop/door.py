"""Scripted operator for door opening: approach, grasp the lever, press it (a force intent: the
lever spring needs ≈ 25 N), push the door open by the handle while the base advances into the
doorway (the arm holds the door past 1.1 rad against the closer), let go, tuck the arm and drive
through (the body keeps the door open)."""

from __future__ import annotations

import mujoco
import numpy as np

from fwbc.sim.robot_sim import HOME_ARM_Q_RAD
from fwbc.sim.tasks.base import base_pose, grasped, touching
from fwbc.sim.tasks.door import Door
from fwbc.teleop.operator import Operator, OperatorAction

OPEN, CLOSED = 0.04, 0.0
TUCK_ARM_Q_RAD = np.array([0.0, -1.9, 2.6, 0.0, -0.7, 0.0])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def mat_to_quat_wxyz(r: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r).ravel())
    return q


class DoorOperator(Operator):
    states = ("approach", "pregrasp", "reach", "close", "press", "push", "release", "tuck", "cross")
    grasp_along_bar_m = 0.07
    grasp_offset_m = 0.02  # E ahead of the bar axis (bar centred in the pads)
    standoff_m = 0.56
    press_rad = 0.55
    press_force_n = 30.0  # along the lever's travel, on top of the pose target
    open_door_rad = 1.28  # the hand leads the door towards this angle
    release_door_rad = 1.2
    # the closer needs ≈ 43–70 N at the handle (stiffness ±15 %; preload at the stop, more past 1 rad)
    push_force_n = 70.0
    stall_s = 1.0  # no progress for this long while pushing: let go (a human would not force it)
    cross_y_m = -0.14
    advance_mps = 0.12
    doorway_x_m = 0.22  # how far past the wall plane the base goes while the arm holds the door
    push_reach_m = 0.57  # E within this of the shoulder while pushing: the elbow stays bent (measured ≥ 0.43 rad)
    # labelling a policy's states (DAgger, `labelling`): the operator's own approach ends only within
    # 1.5 cm of its standoff below 3 cm/s, which a policy's base never met, so 98.5–100 % of the door's
    # DAgger labels were "arm home, gripper open, drive to the standoff" — also with the policy's hand
    # closed on the handle. As a labeller it starts the grasp within `near_m` below
    # `label_start_speed_mps` (the arm reaches the handle from there), re-approaches when the base
    # drifts `label_lost_m` away, closes only on the measured hand, goes on from a grasp the policy
    # made, and starts again when the handle is lost (as WipeOperator). Starting again was a full
    # approach (one "arm home" frame, 1.5 s of the pre-grasp pose 12 cm in front of the handle, the
    # reach): where the policy's open hand hovered 3–10 cm from the handle, 25–28 % of the labels said
    # "arm home" and 10–14 % "pull back" (benchmarks/dagger_hover_labels.py), against "go and grasp"
    # in the demonstrations. So a grasp that failed or a handle that was lost is grasped again straight
    # from where the measured hand is (`_regrasp`), and a policy whose hand is already within
    # `label_hand_near_m` of the grasp pose is labelled to grasp, not to drive its base to the standoff
    near_m = 0.06
    label_start_speed_mps = 0.15
    label_lost_m = 0.12
    label_grasp_tol_m = 0.02
    label_regrasp_s = 3.0  # closed this long without the handle in the pads: start again
    label_hand_near_m = 0.10
    # guarded reach (`grasp_guarded`): a timed reach stops at one depth that a policy must judge from
    # the cameras (its closes on air come 3.7-4.4 cm short: docs/policy.md). This one advances along
    # the approach until the palm meets the bar (felt, as through the arm's joint torques) and closes
    # there, so the cue to close is contact, not a depth seen at 48 px
    guard_speed_mps = 0.06
    guard_past_m = 0.05  # at most this past the timed grasp pose (the palm meets the bar ≈ 1.9 cm past it)
    guard_timeout_s = 1.0  # at the end of the advance with no contact: close there
    guard_hold_back_m = 0.015  # once felt, the target steps back this from the advancing one (the press ≈ 10-20 N)

    def __init__(self, task, wbc, force: bool = True):
        super().__init__(task, wbc, force)
        self._best, self._t_best, self._advance = 0.0, 0.0, None  # push progress, set when the push starts
        self._cross_checked = False
        self._held_frames = 0  # consecutive frames with the handle in both pads (negative: not in them)
        self._direct = False  # labelling: the reach goes straight from the measured hand to the grasp
        # The operator parks within 0.2 cm of one pose relative to the bar, so without a scatter its
        # demonstrations reach the bar from one place only and a policy learns a fixed reach (a base
        # parked 3 cm off then closes 3 cm off: docs/policy.md); its own RNG, so the world's draws stay
        m = float(task.grasp_scatter_m)
        self.grasp_offset_xy_m = np.random.default_rng(task.p.seed + 7_919).uniform(-m, m, 2) if m > 0 else np.zeros(2)
        self.guarded = float(task.grasp_guarded) > 0.5
        self._grasp_back_m = 0.0  # where along the approach the hand holds the bar (< 0: past the timed pose)
        self._palm = np.array([task.sim.model.geom("palm").id])

    def _regrasp(self, t: float) -> None:
        """Labelling: reach the grasp pose again from where the policy's arm is (the label's arm
        trajectory restarts from the measured arm, then moves at the operator's own speed)."""
        self.goto("reach", t)
        self._direct = True
        self._last_q = self._last_ee = None

    @classmethod
    def grasp_point_world(cls, task: Door, lever: float, door: float, back_m: float = 0.0) -> np.ndarray:
        """Where E holds the handle at the given lever and door angles (world, m), `back_m` behind it."""
        normal = rot_z(door) @ np.array([1.0, 0, 0])
        return task.handle_point_world(cls.grasp_along_bar_m, lever, door) + (cls.grasp_offset_m - back_m) * normal

    def _ee(self, sim, door: float, lever: float, back_m: float = 0.0):
        """E pose target in B for holding the handle at the given door and lever angles."""
        p = self.grasp_point_world(self.task, lever, door, back_m)
        normal = rot_z(door) @ np.array([1.0, 0, 0])
        r_w = rot_z(door) @ rot_x(np.pi / 2 - lever)
        pos, rot = base_pose(sim)
        return rot.T @ (p - pos), mat_to_quat_wxyz(rot.T @ r_w), rot.T @ normal

    def _follow_the_world(self, t: float, s, sim, standoff: np.ndarray) -> str:
        """As a DAgger labeller, the phase follows the world: a grasp the policy made, a handle it
        lost, a base it drove off (the operator's own demonstrations never reach these states)."""
        held = grasped(sim, self.task.handle_geoms)
        self._held_frames = max(self._held_frames, 0) + 1 if held else min(self._held_frames, 0) - 1
        st = self.state
        if st in ("approach", "pregrasp", "reach") and self._held_frames >= 3:
            self.goto("close", t)
        elif st in ("press", "push") and self._held_frames <= -5:  # 1/3 s without the handle
            self._regrasp(t)
        elif st == "close" and self._held_frames < 0 and self.elapsed(t) > self.label_regrasp_s:
            self._regrasp(t)
        elif st in ("pregrasp", "reach") and self.drive_to(sim, standoff, 0.0)[1] > self.label_lost_m:
            self.goto("approach", t)  # the policy drove off: approach again
            self._direct = False
        elif (
            st in ("approach", "pregrasp")
            and self.drive_to(sim, standoff, 0.0)[1] < self.label_lost_m
            and np.linalg.norm(sim.data.qvel[0:2]) < self.label_start_speed_mps
            and self.hand_error_m(s, self._ee(sim, 0.0, 0.0)[0]) < self.label_hand_near_m
        ):
            self._regrasp(t)  # the policy's hand is at the handle already: grasp from there
        return self.state

    def act(self, t, s, sim) -> OperatorAction:
        task: Door = self.task
        zero = np.zeros(3)
        st = self.state
        if st == "start":
            self.goto("approach", t)
            st = self.state
        g = task.handle_point_world(self.grasp_along_bar_m, 0.0, 0.0)
        standoff = np.array([g[0] - self.standoff_m, g[1]]) + self.grasp_offset_xy_m
        if self.labelling:
            st = self._follow_the_world(t, s, sim, standoff)
        if st == "approach":
            u, dist = self.drive_to(sim, standoff, 0.0)
            speed = np.linalg.norm(sim.data.qvel[0:2])
            if dist < 0.015 and speed < 0.03:
                self.goto("pregrasp", t)
            elif self.labelling and dist < self.near_m and speed < self.label_start_speed_mps:
                self.goto("pregrasp", t)
            return self.output(sim, s, u, arm_q=HOME_ARM_Q_RAD, gripper=OPEN)
        if st == "reach" and self.guarded and not self.labelling:
            back = max(0.12 - self.guard_speed_mps * self.elapsed(t), -self.guard_past_m)
            pos, quat, _ = self._ee(sim, 0.0, 0.0, back_m=back)
            t_end = (0.12 + self.guard_past_m) / self.guard_speed_mps + self.guard_timeout_s
            if touching(sim, self._palm, task.handle_geoms) or self.elapsed(t) > t_end:
                self._grasp_back_m = back + self.guard_hold_back_m
                self.goto("close", t)
            phase = "touch" if sim.ground_truth().contact else "free"
            return self.output(sim, s, zero, ee_pos_b=pos, ee_quat_b=quat, gripper=OPEN, phase=phase)
        if st in ("pregrasp", "reach"):
            a = (1.0 if self._direct else min(1.0, self.elapsed(t) / 1.2)) if st == "reach" else 0.0
            pos, quat, _ = self._ee(sim, 0.0, 0.0, back_m=0.12 * (1 - a))
            if self.labelling and st == "reach":  # close when the policy's hand is at the handle
                if a >= 1.0 and self.hand_error_m(s, pos) < self.label_grasp_tol_m:
                    self.goto("close", t)
            elif self.elapsed(t) > (1.5 if st == "pregrasp" else 1.6):
                self.goto("reach" if st == "pregrasp" else "close", t)
            touch = sim.ground_truth().contact
            return self.output(
                sim, s, zero, ee_pos_b=pos, ee_quat_b=quat, gripper=OPEN, phase="touch" if touch else "free"
            )
        gb = self._grasp_back_m
        if st == "close":
            pos, quat, _ = self._ee(sim, 0.0, 0.0, back_m=gb)
            if self.elapsed(t) > 0.8 and (not self.labelling or self._held_frames > 0):
                self.goto("press", t)
            return self.output(sim, s, zero, ee_pos_b=pos, ee_quat_b=quat, gripper=CLOSED, phase="touch")
        if st == "press":
            a = min(1.0, self.elapsed(t) / 1.0)
            lever = self.press_rad * a
            pos, quat, _ = self._ee(sim, 0.0, lever, back_m=gb)
            travel_w = rot_z(0.0) @ np.array([0.0, -np.sin(lever), -np.cos(lever)])  # the bar tip's motion
            force = self.press_force_n * a * (base_pose(sim)[1].T @ travel_w)
            if self.elapsed(t) > 1.3 and not task.latched():
                self.goto("push", t)
                self._best, self._t_best, self._advance = task.door_angle(), t, None
            elif self.elapsed(t) > 4.0:  # the latch did not release: press again
                self.goto("close", t)
            return self.output(
                sim, s, zero, ee_pos_b=pos, ee_quat_b=quat, gripper=CLOSED, force_b=force, phase="transition"
            )
        if st == "push":
            door_now = task.door_angle()
            door_cmd = min(door_now + 0.12, self.open_door_rad)
            pos, quat, normal_b = self._ee(sim, door_cmd, self.press_rad, back_m=gb)
            pos = self.within_reach(pos, self.push_reach_m)
            g = task.handle_point_world(self.grasp_along_bar_m, self.press_rad, door_now)
            goal = np.array([min(g[0] - self.standoff_m, task.wall_x + self.doorway_x_m), g[1]])
            if door_now > 0.6:  # the leaf has cleared the opening: line up with the doorway
                goal[1] = self.cross_y_m
            u, _ = self.drive_to(sim, goal, 0.0, gain=1.0)
            # the advance is a velocity plan, as a policy commands it: from the start of the push (the base
            # leans in: parked wheels alone hold only ≈ 40 N, less than a stiff closer's preload), drive at
            # `advance_mps` for the time the planned distance takes; a body that loses speed under
            # the closer's load (no support) falls short and the arm cannot hold the door far enough
            if self._advance is None:
                x0 = float(base_pose(sim)[0][0])
                self._advance = (t, max(task.wall_x + self.doorway_x_m - x0, 0.0) / self.advance_mps)
            going = t - self._advance[0] < self._advance[1]
            u[0] = self.advance_mps if going else 0.0
            travel_w = rot_z(door_now) @ np.array([0.0, -np.sin(self.press_rad), -np.cos(self.press_rad)])
            force = self.push_force_n * min(1.0, self.elapsed(t) / 0.5) * normal_b
            force = force + self.press_force_n * (base_pose(sim)[1].T @ travel_w)  # keep the lever down
            if door_now > self._best + 0.02:
                self._best, self._t_best = door_now, t
            if door_now > self.release_door_rad or t - self._t_best > self.stall_s:
                self.goto("release", t)
            elif task.latched():  # the lever came up before the door left the stop: press again
                self.goto("press", t)
            return self.output(
                sim, s, u, ee_pos_b=pos, ee_quat_b=quat, gripper=CLOSED, force_b=force, phase="contact-hold"
            )
        if st == "release":
            door = task.door_angle()
            back = 0.08 * min(1.0, self.elapsed(t) / 0.6)
            pos, quat, _ = self._ee(sim, door, 0.0, back_m=gb + back)
            if self.elapsed(t) > 0.7:
                self.goto("tuck", t)
            return self.output(sim, s, zero, ee_pos_b=pos, ee_quat_b=quat, gripper=OPEN, phase="release")
        if st == "tuck":
            if self.elapsed(t) > 0.8:
                self.goto("cross", t)
            return self.output(sim, s, zero, arm_q=TUCK_ARM_Q_RAD, gripper=OPEN)
        # cross: drive through; the body pushes the door
        if not self._cross_checked:  # on the first cross frame
            self._cross_checked = True
            if task.door_angle() < 0.5:  # the door fell shut after a failed push: give up, do not ram it
                self.done = True
        goal = np.array([task.wall_x + 1.2, self.cross_y_m])
        u, dist = self.drive_to(sim, goal, 0.0, gain=1.0)
        u[0] = min(max(u[0], 0.0), 0.35)
        if base_pose(sim)[0][0] > task.wall_x + task.wall_thickness_m + task.cross_margin_m + 0.1:
            self.done = True
        return self.output(sim, s, u, arm_q=TUCK_ARM_Q_RAD, gripper=OPEN)
