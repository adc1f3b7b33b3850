"""The demonstrator's body support: the `support` compensation mode (privileged, sim only).

A skilled operator drives against the load so the body does not lag or drift: while the base is
driven (|u_nom| above `driving_mps`) and the arm bears a horizontal load above `load_on_n`,
u_exec = u_nom + r with r = −c · [F_x, F_y, 0] of the true body-frame load and c = R²/(4 k_v) — the
speed deficit the proportional wheel-velocity servos develop under that load, with this episode's
true gain k_v (randomised per episode, docs/sim.md) — bounded by ±`limit`; otherwise r decays to 0.
No yaw term: the WBC's gyro yaw-rate PI already removes the yaw-rate deficit a load moment causes,
so a yaw feed-forward is a yaw-rate bias the PI then tracks (measured on door seed 3 with the earlier
−c M_z/ℓ² term: +0.3 rad/s, saturated, the operator counter-steering −0.3 rad/s).
While the base is commanded still the WBC parks the wheels and rolling resistance holds most of
the load (the body creeps by mm, docs/tasks.md): a feed-forward there would drive the body into the
contact. r = u_exec − u_nom is what the learned compensation is trained to
reproduce; it depends on the load and on k_v, which the generator never sees, so it cannot be
memorised as one constant. Feed-forward, not a velocity feedback: a PI on the true body velocity
limit-cycles with the steering (measured: ±3 cm, ±0.2 m/s around a positioning goal).
"""

from __future__ import annotations

import mujoco
import numpy as np

from fwbc.compensation.chain import ChainOutput
from fwbc.compensation.shaper import RESIDUAL_LIMIT


class BodySupport:
    limit = np.array([*RESIDUAL_LIMIT[:2], 0.0])  # no yaw term (below)
    load_on_n = 8.0
    driving_mps = 0.02
    release_decay = 0.98  # per tick when not supporting (≈ 0.25 s time constant)

    # integral on the true body-speed deficit along the travel (x): the wheels' creep under load. Not
    # laterally: there the operator's own position feedback holds the line, and a lateral integral
    # winds up against the door's sideways pull and drives the wheels sideways under it (validation
    # door seeds 31071, 31087: the body rolled over, 44° at the release)
    creep_ki_per_s = 1.5

    def __init__(self, sim, wbc):
        r = wbc.fig.legs.wheel_radius_m
        self.gain_m_per_s_per_n = r**2 / (4 * sim.wheel_kv_nms_per_rad)
        self.dt_s = 1.0 / sim.control_hz
        self.reset()

    def reset(self) -> None:
        self.r = np.zeros(3)
        self.creep_x = 0.0  # m/s

    def residual(self, u_nom: np.ndarray, gt) -> np.ndarray:
        f = gt.wrench_body[:3]
        u = np.asarray(u_nom, float)
        driving = float(np.hypot(u[0], u[1])) > self.driving_mps
        if gt.contact and driving and float(np.hypot(f[0], f[1])) >= self.load_on_n:
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, np.asarray(gt.base_quat_wxyz, float))
            v_b = rot.reshape(3, 3).T @ np.asarray(gt.base_lin_vel_w_mps, float)
            lim = float(self.limit[0])
            self.creep_x = min(max(self.creep_x + self.creep_ki_per_s * self.dt_s * (u[0] - v_b[0]), -lim), lim)
            r = -self.gain_m_per_s_per_n * np.array([f[0], f[1], 0.0]) + np.array([self.creep_x, 0.0, 0.0])
            self.r = np.clip(r, -self.limit, self.limit)
        else:
            self.r = self.r * self.release_decay
            self.creep_x *= self.release_decay
        return self.r.copy()

    def step(self, u_nom: np.ndarray, gt) -> ChainOutput:
        r = self.residual(u_nom, gt)
        return ChainOutput(np.asarray(u_nom, float) + r, r, r, np.asarray(gt.wrench_body, float), None)
