"""Scripted operator for whiteboard wiping: pick the eraser, wipe each stain region in a raster
with a normal force command (and a tangential one against friction), put the eraser back.

Like a teleoperator it knows the board only as the cameras show it — at its nominal distance, upright
(`Wipe.nominal_board_x_m`; the true one is ±5 cm and ±5° off) — and finds the surface by feel: it
advances until it feels contact, then adjusts the hand's depth at 15 Hz until the felt normal force
(`Wipe.fn_felt_n`, the haptic channel) equals its force intent. Without the force intent
(`force=False`) it has neither the press nor the feel: the hand goes to the nominal surface."""

from __future__ import annotations

import numpy as np

from fwbc.robot.interface import POLICY_HZ
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD
from fwbc.sim.tasks.base import base_pose, grasped
from fwbc.sim.tasks.wipe import Wipe
from fwbc.teleop.operator import Operator, OperatorAction

OPEN, CLOSED = 0.04, 0.0


class WipeOperator(Operator):
    states = (
        *("approach", "pregrasp", "reach", "close", "lift", "to_board", "press", "wipe", "lift_off"),
        *("to_table", "lower", "release", "retreat", "leave"),
    )
    standoff_m = 0.56  # eraser ahead of B while picking / placing
    board_reach_m = 0.50  # E ahead of B while wiping
    grasp_offset_m = 0.02  # E ahead of the eraser centre: its back face on the palm
    normal_force_n = 18.0
    friction_ff = 0.3  # tangential force command = friction_ff × normal force, along the stroke
    stroke_speed_mps = 0.15
    stroke_step_m = 0.035
    max_passes = 3
    lateral_reach_m = 0.15  # wipe a region this far to the side without moving the base
    seek_speed_mps = 0.02  # advance while no contact is felt
    depth_gain_m_per_ns = 0.0025  # depth change per N of force error per s
    depth_limit_m = 0.08
    near_m = 0.06  # base this close to its standoff: the hand starts down to the pre-grasp pose
    approach_tol_m = 0.025  # base this close (and slower than 4 cm/s): stop, the arm reaches from here
    # labelling a policy's states (DAgger, `labelling`): a policy that passes the standoff at 0.1–0.5
    # m/s never meets the operator's own stop condition, so no pick was ever labelled; here the pick
    # starts within `near_m` below this speed (the arm reaches the eraser from 6 cm off), goes back
    # to the approach when the base drifts `label_lost_m` away, and closes only on the measured hand
    label_start_speed_mps = 0.15
    label_lost_m = 0.12
    label_grasp_tol_m = 0.02
    # and the press: the operator's own press starts only within 1.5 cm of its stop before the board,
    # while the policies stood 2–8 cm short with the arm in its carry pose, labelled "drive on"; as a
    # labeller it presses from where the base stands still within this of its stop along the board
    # normal, and sideways within `lateral_reach_m` (as its own later regions)
    label_press_m = 0.08
    label_press_speed_mps = 0.04
    # with the task's `reach_on_arrival`: over the base's last this much to its stop before the board
    # the hand moves from the carry pose to where the press starts, as the pick's hand goes down
    # within `near_m` (docs/policy.md "Why the press may not start")
    arrival_reach_m = 0.10

    def __init__(self, task, wbc, force: bool = True):
        super().__init__(task, wbc, force)
        self.passes = 0
        self.box_i = 0
        self.path: list[np.ndarray] = []
        self.depth_m = 0.0  # hand depth past the nominal surface, found by feel
        self.surface_m: float | None = None  # the depth where the surface was felt last
        self._held_frames = 0  # consecutive frames with the eraser in both pads (negative: not in them)
        self.grip_xy: np.ndarray | None = None  # where the hand closed on the eraser (world, m)
        # demonstrations of the pick from where a policy stops, not only from the standoff (DART-like
        # state coverage): the base stops this far off it (world x, y; m), the arm reaches the eraser
        # from there; its own RNG, so the world's draws stay as they are
        self.pick_offset_m = self._scatter(task.p.seed + 7_919, task.pick_scatter_m, 2)
        # and of the press from where a policy stands short of (or past) the board: the base stops this
        # far off its reach along world x (m), the arm presses from there (the policies of docs/policy.md
        # stood 2–8 cm short with the arm in its carry pose: the operator's labels there said "drive on")
        self.press_offset_x_m = float(self._scatter(task.p.seed + 104_729, task.press_scatter_m, 1)[0])

    @staticmethod
    def _scatter(seed: int, half_width_m: float, n: int) -> np.ndarray:
        """n offsets uniform within ± half_width_m from the operator's own RNG; zeros (no draw) at 0."""
        m = float(half_width_m)
        return np.random.default_rng(seed).uniform(-m, m, n) if m > 0 else np.zeros(n)

    def _press_start_depth_m(self) -> float:
        """Where the press starts along the board normal, from the face: 6 cm before the nominal
        surface, or 2 cm before where it was felt."""
        return -0.06 if self.surface_m is None else self.surface_m - 0.02

    def _raster(self, box) -> list[np.ndarray]:
        y0, y1, z0, z1 = box
        zs = np.arange(z1 - 0.02, z0 + 0.02 - 1e-9, -self.stroke_step_m)
        if len(zs) == 0:
            zs = np.array([(z0 + z1) / 2])
        pts = []
        for i, z in enumerate(zs):
            a, b = (y0 + 0.02, y1 - 0.02) if i % 2 == 0 else (y1 - 0.02, y0 + 0.02)
            pts += [np.array([a, z]), np.array([b, z])]
        return pts

    def _feel(self, force_target_n: float) -> None:
        """One frame of finding the surface by feel (no feel without the force intent)."""
        dt = 1.0 / POLICY_HZ
        if not self.force:
            self.depth_m = min(self.depth_m + self.seek_speed_mps * dt, 0.0)  # to the nominal surface
            return
        felt = self.task.fn_felt_n
        if felt < 2.0:
            step = self.seek_speed_mps * dt
        else:
            step = float(np.clip(self.depth_gain_m_per_ns * (force_target_n - felt) * dt, -0.06 * dt, 0.06 * dt))
        self.depth_m = float(np.clip(self.depth_m + step, -self.depth_limit_m, self.depth_limit_m))

    def act(self, t, s, sim) -> OperatorAction:
        task: Wipe = self.task
        zero = np.zeros(3)
        st = self.state
        er = task.eraser_pos()
        grasp_z = task.table_top_m + task.eraser_half_m[2]
        ex, ey = task.eraser_xy0
        pick_base = np.array([ex - self.standoff_m, ey]) + self.pick_offset_m
        inset = task.eraser_half_m[0] - self.grasp_offset_m  # E behind the eraser's front face

        def contact_x(z):  # E x with the eraser face on the nominal board
            return task.nominal_board_x_m - inset

        n_b = base_pose(sim)[1].T @ np.array([1.0, 0.0, 0.0])  # into the nominal board, in B
        lean_q = None  # upright, as the nominal board
        boxes = task.stain_boxes()
        if st == "start":
            self.goto("approach", t)
            st = self.state
        # the world, not the clock, says where in the pick it is: a DAgger policy may have picked the
        # eraser before the operator's own approach ended, or missed it; a human would go on, or retry
        held = grasped(sim, task.eraser_geoms)
        self._held_frames = max(self._held_frames, 0) + 1 if held else min(self._held_frames, 0) - 1
        if st in ("approach", "pregrasp", "reach") and self._held_frames >= 3:
            self.goto("close", t)
            st = self.state
        elif st in ("lift", "to_board", "press", "wipe") and self._held_frames <= -5:  # 1/3 s without it
            self.grip_xy = None
            self.goto("approach", t)
            st = self.state
        pregrasp_w = np.array([er[0] - 0.12, ey, grasp_z])  # the hand behind the eraser
        if st in ("pregrasp", "reach") and self.labelling and self.drive_to(sim, pick_base, 0.0)[1] > self.label_lost_m:
            self.goto("approach", t)  # the policy drove off: approach again
            st = self.state
        if st == "approach":
            u, dist = self.drive_to(sim, pick_base, 0.0)
            speed = np.linalg.norm(sim.data.qvel[0:2])
            if dist < self.approach_tol_m and speed < 0.04:
                self.goto("pregrasp", t)
            elif self.labelling and dist < self.near_m and speed < self.label_start_speed_mps:
                self.goto("pregrasp", t)
            if dist < self.near_m:  # the last centimetres: the hand goes down behind the eraser meanwhile
                return self.output(sim, s, u, ee_pos_b=self.ee_world_to_body(sim, pregrasp_w), gripper=OPEN)
            return self.output(sim, s, u, arm_q=HOME_ARM_Q_RAD, gripper=OPEN)
        if st == "pregrasp":  # until the hand is there (a timed hold of a still robot has no visible end)
            target_b = self.ee_world_to_body(sim, pregrasp_w)
            if (self.elapsed(t) > 0.2 and self.arm_settled(s, target_b)) or self.elapsed(t) > 2.0:
                self.goto("reach", t)
            return self.output(sim, s, zero, ee_pos_b=target_b, gripper=OPEN)
        if st == "reach":  # slide forward until the palm is on the eraser's back face
            a = min(1.0, self.elapsed(t) / 1.2)
            target_b = self.ee_world_to_body(sim, [er[0] - 0.12 + a * (0.12 + self.grasp_offset_m), er[1], grasp_z])
            if self.labelling:  # close when the policy's hand is on the eraser, however long that takes
                if a >= 1.0 and self.hand_error_m(s, target_b) < self.label_grasp_tol_m:
                    self.goto("close", t)
            elif (a >= 1.0 and self.arm_settled(s, target_b)) or self.elapsed(t) > 1.8:
                self.goto("close", t)
            return self.output(sim, s, zero, ee_pos_b=target_b, gripper=OPEN)
        if st == "close":
            if self.grip_xy is None:
                self.grip_xy = np.array([er[0] + self.grasp_offset_m, er[1]])
            if self.elapsed(t) > 0.8:
                self.goto("lift", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [*self.grip_xy, grasp_z]),
                gripper=CLOSED,
                phase="contact-hold",
            )
        if st == "lift":
            z = grasp_z + 0.08 * min(1.0, self.elapsed(t) / 1.0)
            if self.elapsed(t) > 1.2:
                self.goto("to_board", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [*self.grip_xy, z]),
                gripper=CLOSED,
                phase="contact-hold",
            )
        if st == "to_board":
            box = boxes[self.box_i]
            yc, zc = (box[0] + box[1]) / 2, (box[2] + box[3]) / 2
            # where the base stops sideways: before the region's centre, or before the board's
            base_y = 0.0 if task.press_at_centre else yc
            pos = base_pose(sim)[0]
            press_at = np.array([contact_x(zc) - self.board_reach_m + self.press_offset_x_m, base_y])
            goal = press_at
            if pos[1] > 0.3 and pos[0] < goal[0] - 0.05:  # clear of the side table first
                goal = np.array([pos[0], 0.25])
            u, dist = self.drive_to(sim, goal, 0.0)
            carry_z = task.board_mid_z_m if task.carry_at_centre else zc  # the hand's height on the way
            ee_b = np.array([self.board_reach_m - 0.08, 0.0, carry_z - float(base_pose(sim)[0][2])])
            to_stop_m = float(np.linalg.norm(pos[:2] - press_at))  # not `dist`: the goal may be a detour
            if task.reach_on_arrival and to_stop_m < self.arrival_reach_m:
                # the press's first target (as the press state sets it), blended in with the distance
                y0, z0 = self._raster(box)[0]
                start_b = self.ee_world_to_body(sim, [contact_x(z0) + self._press_start_depth_m(), y0, z0])
                a = 1.0 - to_stop_m / self.arrival_reach_m
                ee_b = (1.0 - a) * ee_b + a * start_b
            speed = np.linalg.norm(sim.data.qvel[0:2])
            # a region within the arm's lateral reach of where the base already stands: no base move
            in_reach = abs(pos[0] - goal[0]) < 0.03 and abs(pos[1] - base_y) < self.lateral_reach_m
            if in_reach and speed < 0.03 and (self.box_i or self.passes):
                u, dist = zero, 0.0
            # labelling: a policy standing still short of (or past) the stop, within the arm's reach
            press_here = (
                self.labelling
                and abs(pos[0] - press_at[0]) < self.label_press_m
                and abs(pos[1] - base_y) < self.lateral_reach_m
                and speed < self.label_press_speed_mps
            )
            if press_here or (dist < 0.015 and speed < 0.03 and (abs(pos[1] - base_y) < 0.02 or in_reach)):
                self.path = self._raster(box)
                self.depth_m = self._press_start_depth_m()
                self.goto("press", t)
            return self.output(sim, s, u, ee_pos_b=ee_b, gripper=CLOSED, phase="contact-hold")
        if st == "press":
            y, z = self.path[0]
            a = min(1.0, self.elapsed(t) / 1.0)
            self._feel(a * self.normal_force_n)
            x = contact_x(z) + self.depth_m
            f = self.normal_force_n * n_b if self.task.fn_felt_n > 2.0 else zero  # press once it touches
            # with a feel: press until the force is there (or 4 s); without one, for a fixed 1.3 s
            felt_ok = self.force and self.task.fn_felt_n >= 0.7 * self.normal_force_n and self.elapsed(t) > 0.5
            if felt_ok or self.elapsed(t) > (4.0 if self.force else 1.3):
                self.seg_start = t
                self.goto("wipe", t)
            touch = sim.ground_truth().contact
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [x, y, z]),
                ee_quat_b=lean_q,
                gripper=CLOSED,
                force_b=f,
                phase="transition" if touch else "contact-hold",
            )
        if st == "wipe":
            p0, p1 = self.path[0], self.path[1]
            seg = p1 - p0
            length = max(float(np.linalg.norm(seg)), 1e-6)
            a = min(1.0, self.elapsed(t) * self.stroke_speed_mps / length)
            y, z = p0 + a * seg
            direction_b = np.array([0.0, seg[0], seg[1]]) / length
            f = self.normal_force_n * n_b + self.friction_ff * self.normal_force_n * direction_b
            self._feel(self.normal_force_n)
            if a >= 1.0:
                self.path.pop(0)
                self.goto("wipe", t)
                if len(self.path) < 2:
                    if self.force:  # remember where the surface was felt, for the next region
                        self.surface_m = self.depth_m
                    self.goto("lift_off", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [contact_x(z) + self.depth_m, y, z]),
                ee_quat_b=lean_q,
                gripper=CLOSED,
                force_b=f,
                phase="contact-hold",
            )
        if st == "lift_off":
            box = boxes[self.box_i]
            zc = (box[2] + box[3]) / 2
            a = min(1.0, self.elapsed(t) / 0.6)
            y = float(base_pose(sim)[0][1])
            if self.elapsed(t) > 0.8:
                self.box_i += 1
                if self.box_i >= len(boxes):
                    self.passes += 1
                    self.box_i = 0
                    clean = task.cleaned_fraction() >= task.clean_goal and self.passes >= task.min_passes
                    done = clean or self.passes >= self.max_passes
                    self.goto("to_table" if done else "to_board", t)
                else:
                    self.goto("to_board", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [contact_x(zc) + self.depth_m - 0.08 * a, y, zc]),
                ee_quat_b=lean_q,
                gripper=CLOSED,
                phase="release",
            )
        if st == "to_table":
            pos = base_pose(sim)[0]
            goal = pick_base
            if pos[0] > pick_base[0] + 0.05 and abs(pos[1] - ey) > 0.05:  # back off from the board first
                goal = np.array([pick_base[0], pos[1]])
            u, dist = self.drive_to(sim, goal, 0.0)
            ee_b = np.array([self.standoff_m, 0.0, grasp_z + 0.08 - float(base_pose(sim)[0][2])])
            if dist < 0.015 and np.linalg.norm(sim.data.qvel[0:2]) < 0.03:
                self.goto("lower", t)
            return self.output(sim, s, u, ee_pos_b=ee_b, gripper=CLOSED, phase="contact-hold")
        if st == "lower":
            z = grasp_z + 0.08 - 0.078 * min(1.0, self.elapsed(t) / 1.2)
            if self.elapsed(t) > 1.5:
                self.goto("release", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [ex + self.grasp_offset_m, ey, z]),
                gripper=CLOSED,
                phase="contact-hold",
            )
        if st == "release":
            if self.elapsed(t) > 0.8:
                self.goto("retreat", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [ex + self.grasp_offset_m, ey, grasp_z + 0.002]),
                gripper=OPEN,
                phase="release",
            )
        if st == "retreat":
            a = min(1.0, self.elapsed(t) / 1.0)
            if self.elapsed(t) > 1.2:
                self.goto("leave", t)
            return self.output(
                sim,
                s,
                zero,
                ee_pos_b=self.ee_world_to_body(sim, [ex + self.grasp_offset_m - 0.15 * a, ey, grasp_z + 0.05 * a]),
                gripper=OPEN,
            )
        u = np.array([-0.3, 0.0, 0.0]) if self.elapsed(t) < 1.5 else zero
        if self.elapsed(t) > 2.0:
            self.done = True
        return self.output(sim, s, u, arm_q=HOME_ARM_Q_RAD, gripper=OPEN)
