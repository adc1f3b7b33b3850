"""Sim-only ground truth of the external load on the arm.

Everything that acts on the arm system (arm links, palm, fingers) from outside it counts: every
contact with another body (the world, a door, a held object: a held payload's weight reaches the
arm through the finger contacts) and any `xfrc_applied` on an arm body (a scripted push).
gt_tau_ext = arm rows of Σ J_cᵀ f_c; wrenches are [force(3), moment(3)].
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass
class GroundTruth:
    tau_ext_nm: np.ndarray  # (6,) arm joints
    wrench_ee: np.ndarray  # (6,) in E, moment about E's origin
    wrench_body: np.ndarray  # (6,) in B, moment about B's origin
    base_pos_m: np.ndarray  # (3,) world
    base_quat_wxyz: np.ndarray  # (4,)
    # (6,) [linear velocity of B's origin in W (m/s), angular velocity in B (rad/s)]: MuJoCo's
    # free-joint qvel, kept whole because the stream's `gt_base_vel` has this layout (DESIGN.md §3)
    base_vel_lin_w_ang_b: np.ndarray
    contact: bool

    @property
    def base_lin_vel_w_mps(self) -> np.ndarray:
        return self.base_vel_lin_w_ang_b[:3]

    @property
    def base_ang_vel_b_radps(self) -> np.ndarray:
        return self.base_vel_lin_w_ang_b[3:]


class GroundTruthProbe:
    """Precomputes the index sets once; `read(d)` costs one mj_jac per external arm contact."""

    def __init__(
        self,
        m: mujoco.MjModel,
        arm_body_names: list[str],
        arm_dof_idx: np.ndarray,
        ee_site: str,
        base_body: str,
        base_free_joint: str,
    ):
        self.m = m
        arm_bodies = np.array([m.body(n).id for n in arm_body_names])
        self.is_arm_body = np.zeros(m.nbody, dtype=bool)
        self.is_arm_body[arm_bodies] = True
        self.arm_bodies = arm_bodies
        self.arm_dof_idx = np.asarray(arm_dof_idx)
        self.ee_site = m.site(ee_site).id
        self.base_body = m.body(base_body).id
        j = m.joint(base_free_joint)
        self.base_qadr, self.base_dadr = j.qposadr[0], j.dofadr[0]
        self._f6 = np.zeros(6)
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))

    def external_forces(self, d: mujoco.MjData) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """List of (body, point_world, force_world, torque_world) acting on arm bodies from outside."""
        m = self.m
        out = []
        ncon = d.ncon
        if ncon:
            b1 = m.geom_bodyid[d.contact.geom1[:ncon]]
            b2 = m.geom_bodyid[d.contact.geom2[:ncon]]
            a1, a2 = self.is_arm_body[b1], self.is_arm_body[b2]
            for i in np.flatnonzero(a1 ^ a2):
                mujoco.mj_contactForce(m, d, int(i), self._f6)
                frame = d.contact.frame[i].reshape(3, 3)  # rows: normal, tangent1, tangent2 (world)
                f_world = frame.T @ self._f6[:3]  # force on geom2
                t_world = frame.T @ self._f6[3:]
                if a1[i]:  # the arm is geom1: it receives the opposite force
                    f_world, t_world, body = -f_world, -t_world, int(b1[i])
                else:
                    body = int(b2[i])
                out.append((body, d.contact.pos[i].copy(), f_world, t_world))
        xfrc = d.xfrc_applied[self.arm_bodies]
        pushed = self.arm_bodies[np.any(xfrc, axis=1)] if xfrc.any() else ()
        for b in pushed:  # xfrc_applied acts at the body's centre of mass: [force, torque]
            x = d.xfrc_applied[b]
            out.append((int(b), d.xipos[b].copy(), x[:3].copy(), x[3:].copy()))
        return out

    def read(self, d: mujoco.MjData) -> GroundTruth:
        m = self.m
        forces = self.external_forces(d)
        qa, da = self.base_qadr, self.base_dadr
        if not forces:  # the common free-motion tick
            z6 = np.zeros(6)
            return GroundTruth(
                z6,
                z6.copy(),
                z6.copy(),
                d.qpos[qa : qa + 3].copy(),
                d.qpos[qa + 3 : qa + 7].copy(),
                d.qvel[da : da + 6].copy(),
                False,
            )
        tau = np.zeros(len(self.arm_dof_idx))
        f_sum = np.zeros(3)
        m_ee = np.zeros(3)
        m_body = np.zeros(3)
        p_ee = d.site_xpos[self.ee_site]
        p_b = d.xpos[self.base_body]
        for body, p, f, t in forces:
            mujoco.mj_jac(m, d, self._jacp, self._jacr, p, body)
            tau += (self._jacp[:, self.arm_dof_idx].T @ f) + (self._jacr[:, self.arm_dof_idx].T @ t)
            f_sum += f
            m_ee += np.cross(p - p_ee, f) + t
            m_body += np.cross(p - p_b, f) + t
        r_ee = d.site_xmat[self.ee_site].reshape(3, 3)
        r_b = d.xmat[self.base_body].reshape(3, 3)
        return GroundTruth(
            tau_ext_nm=tau,
            wrench_ee=np.concatenate([r_ee.T @ f_sum, r_ee.T @ m_ee]),
            wrench_body=np.concatenate([r_b.T @ f_sum, r_b.T @ m_body]),
            base_pos_m=d.qpos[qa : qa + 3].copy(),
            base_quat_wxyz=d.qpos[qa + 3 : qa + 7].copy(),
            base_vel_lin_w_ang_b=d.qvel[da : da + 6].copy(),
            contact=bool(forces),
        )


def ee_wrench_to_xfrc(d: mujoco.MjData, body_id: int, ee_site_id: int, wrench_world: np.ndarray) -> np.ndarray:
    """The `xfrc_applied` row (at the body's COM, world frame) equal to `wrench_world` applied at E."""
    f, mom = np.asarray(wrench_world[:3], float), np.asarray(wrench_world[3:], float)
    lever = d.site_xpos[ee_site_id] - d.xipos[body_id]
    return np.concatenate([f, mom + np.cross(lever, f)])
