"""Pinocchio model of the reference embodiment, parsed from the same generated MJCF.

The conversion between MuJoCo's and Pinocchio's generalised coordinates happens here, once:
- base quaternion: MuJoCo qpos[3:7] is wxyz, Pinocchio q[3:7] is xyzw;
- free-joint velocity: MuJoCo qvel[0:3] is the linear velocity in the world frame and qvel[3:6]
  the angular velocity in the body frame; Pinocchio's v[0:6] is the spatial velocity in the body
  frame (linear, angular). So v_lin_pin = Rᵀ v_lin_mj, v_ang_pin = v_ang_mj.
Joint order is the same in both (depth-first over the same tree); `joint_q_index` checks it by name.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from fwbc.robot.description import ARM_JOINT_NAMES, EE_SITE, LEG_NAMES, RobotFigures
from fwbc.robot.mjcf import JointPassive, build_mjcf


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.array([q[1], q[2], q[3], q[0]])


@dataclass
class PinRobot:
    """Pinocchio model + data with the index maps the controller and estimators need."""

    model: pin.Model
    data: pin.Data

    @classmethod
    def build(cls, fig: RobotFigures | None = None, passive: JointPassive | None = None) -> PinRobot:
        xml = build_mjcf(fig, passive, world_xml="", include_floor=False)
        # Pinocchio's MJCF parser reads a path; the file is deleted right after parsing.
        fd, path = tempfile.mkstemp(suffix=".xml")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(xml)
            model = pin.buildModelFromMJCF(path)
        finally:
            os.unlink(path)
        return cls(model=model, data=model.createData())

    # ---- index maps -------------------------------------------------------------------------
    def joint_q_index(self, name: str) -> int:
        return self.model.joints[self.model.getJointId(name)].idx_q

    def joint_v_index(self, name: str) -> int:
        return self.model.joints[self.model.getJointId(name)].idx_v

    @cached_property
    def arm_v_idx(self) -> np.ndarray:
        return np.array([self.joint_v_index(n) for n in ARM_JOINT_NAMES])

    @cached_property
    def arm_q_idx(self) -> np.ndarray:
        return np.array([self.joint_q_index(n) for n in ARM_JOINT_NAMES])

    @cached_property
    def ee_frame_id(self) -> int:
        return self.model.getFrameId(EE_SITE)

    @cached_property
    def wheel_joint_ids(self) -> list[int]:
        return [self.model.getJointId(f"{leg}_wheel") for leg in LEG_NAMES]

    # ---- conversions ------------------------------------------------------------------------
    @staticmethod
    def q_from_mujoco(qpos_mj: np.ndarray) -> np.ndarray:
        q = np.array(qpos_mj, dtype=float, copy=True)
        q[3:7] = quat_wxyz_to_xyzw(qpos_mj[3:7])
        return q

    @staticmethod
    def v_from_mujoco(qpos_mj: np.ndarray, qvel_mj: np.ndarray) -> np.ndarray:
        v = np.array(qvel_mj, dtype=float, copy=True)
        rot = pin.Quaternion(*qpos_mj[3:7]).toRotationMatrix()  # pin.Quaternion(w, x, y, z)
        v[0:3] = rot.T @ qvel_mj[0:3]
        return v

    # ---- dynamics ---------------------------------------------------------------------------
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity g(q) (Pinocchio coordinates)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def ee_jacobian_world(self, q: np.ndarray) -> np.ndarray:
        """6×nv Jacobian of E, rows [linear, angular] in LOCAL_WORLD_ALIGNED (Pinocchio v)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED).copy()

    def ee_placement(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_frame_id].copy()
