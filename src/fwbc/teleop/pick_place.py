"""Scripted operator for bottle pick-and-place."""

from __future__ import annotations

import numpy as np

from fwbc.sim.robot_sim import HOME_ARM_Q_RAD
from fwbc.sim.tasks.pick_place import PickPlace
from fwbc.teleop.operator import Operator, OperatorAction

OPEN, CLOSED = 0.04, 0.0


class PickPlaceOperator(Operator):
    states = ("approach", "pregrasp", "reach", "close", "lift", "move", "lower", "release", "retreat", "leave")
    standoff_m = 0.56  # bottle centre ahead of B's origin while grasping
    grasp_offset_m = 0.01  # E ahead of the bottle centre (pads centred on it, palm clear)

    def act(self, t, s, sim) -> OperatorAction:
        task: PickPlace = self.task
        bottle = task.bottle_pos()
        st = self.state
        zero = np.zeros(3)
        grasp_z = task.table_top_m + task.bottle_half_height_m
        if st == "start":
            self.goto("approach", t)
            st = self.state
        if st == "approach":
            goal = task.bottle_xy0 - np.array([self.standoff_m, 0.0])
            u, dist = self.drive_to(sim, goal, 0.0)
            if dist < 0.015 and np.linalg.norm(sim.data.qvel[0:2]) < 0.03:
                self.goto("pregrasp", t)
            return self.output(sim, s, u, arm_q=HOME_ARM_Q_RAD, gripper=OPEN)
        if st == "pregrasp":
            target = self.ee_world_to_body(sim, [bottle[0] - 0.12, bottle[1], grasp_z])
            if self.elapsed(t) > 1.5:
                self.goto("reach", t)
            return self.output(sim, s, zero, ee_pos_b=target, gripper=OPEN)
        if st == "reach":
            a = min(1.0, self.elapsed(t) / 1.2)
            x = bottle[0] - 0.12 + a * (0.12 + self.grasp_offset_m)
            target = self.ee_world_to_body(sim, [x, bottle[1], grasp_z])
            if self.elapsed(t) > 1.6:
                self.goto("close", t)
            return self.output(sim, s, zero, ee_pos_b=target, gripper=OPEN)
        if st in ("close", "lift", "move", "lower"):
            if st == "close":
                self.grasp_world = np.array([bottle[0] + self.grasp_offset_m, bottle[1], grasp_z])
                if self.elapsed(t) > 0.8:
                    self.goto("lift", t)
                z = grasp_z
                xy = self.grasp_world[:2]
                u = zero
            elif st == "lift":
                z = grasp_z + 0.06 * min(1.0, self.elapsed(t) / 1.0)
                xy = self.grasp_world[:2]
                u = zero
                if self.elapsed(t) > 1.3:
                    self.goto("move", t)
            elif st == "move":
                z = grasp_z + 0.06
                goal_base = task.target_xy - np.array([self.standoff_m, 0.0])
                u, dist = self.drive_to(sim, goal_base, 0.0, gain=1.0)
                xy = task.target_xy + np.array([self.grasp_offset_m, 0.0])
                a = min(1.0, self.elapsed(t) / 2.5)
                xy = (1 - a) * self.grasp_world[:2] + a * xy
                if dist < 0.02 and a >= 1.0 and np.linalg.norm(sim.data.qvel[0:2]) < 0.04:
                    self.goto("lower", t)
            else:  # lower
                z = grasp_z + 0.06 - 0.058 * min(1.0, self.elapsed(t) / 1.2)
                xy = task.target_xy + np.array([self.grasp_offset_m, 0.0])
                u = zero
                if self.elapsed(t) > 1.5:
                    self.goto("release", t)
            target = self.ee_world_to_body(sim, [xy[0], xy[1], z])
            return self.output(sim, s, u, ee_pos_b=target, gripper=CLOSED, phase="contact-hold")
        if st == "release":
            xy = task.target_xy + np.array([self.grasp_offset_m, 0.0])
            target = self.ee_world_to_body(sim, [xy[0], xy[1], grasp_z + 0.002])
            if self.elapsed(t) > 0.8:
                self.goto("retreat", t)
            return self.output(sim, s, zero, ee_pos_b=target, gripper=OPEN, phase="release")
        if st == "retreat":
            a = min(1.0, self.elapsed(t) / 1.0)
            xy = task.target_xy + np.array([self.grasp_offset_m - 0.15 * a, 0.0])
            target = self.ee_world_to_body(sim, [xy[0], xy[1], grasp_z + 0.05 * a])
            if self.elapsed(t) > 1.2:
                self.goto("leave", t)
            return self.output(sim, s, zero, ee_pos_b=target, gripper=OPEN)
        # leave: back off and tuck the arm
        u = np.array([-0.3, 0.0, 0.0]) if self.elapsed(t) < 1.5 else zero
        if self.elapsed(t) > 2.0:
            self.done = True
        return self.output(sim, s, u, arm_q=HOME_ARM_Q_RAD, gripper=OPEN)
