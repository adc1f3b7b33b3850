"""The demonstrator's body support: the `support` compensation mode (privileged, sim only).

A skilled operator drives against the load so the body does not drift: u_exec = u_nom + r with
r = −c ⊙ [F_x, F_y, M_z/ℓ²] of the true body-frame load and c = R²/(4 k_v) — the velocity deficit
the proportional wheel-velocity servos develop under that load, with this episode's true gain k_v
(randomised per episode, docs/sim.md) — bounded by ±`limit`. r = u_exec − u_nom is what the
learned compensation is trained to reproduce (docs/compensation.md); it depends on the body load
and on k_v, which the generator never sees, so it cannot be memorised as one constant.
"""

from __future__ import annotations

import numpy as np

from fwbc.compensation.chain import ChainOutput


class BodySupport:
    limit = np.array([0.15, 0.1, 0.3])

    def __init__(self, sim, wbc):
        r = wbc.fig.legs.wheel_radius_m
        self.gain_m_per_s_per_n = r**2 / (4 * sim.wheel_kv_nms_per_rad)
        self.lever2_m2 = wbc.half_track_m**2

    def residual(self, gt) -> np.ndarray:
        if not gt.contact:
            return np.zeros(3)
        f, m = gt.wrench_body[:3], gt.wrench_body[3:]
        r = -self.gain_m_per_s_per_n * np.array([f[0], f[1], m[2] / self.lever2_m2])
        return np.clip(r, -self.limit, self.limit)

    def step(self, u_nom: np.ndarray, gt) -> ChainOutput:
        r = self.residual(gt)
        return ChainOutput(np.asarray(u_nom, float) + r, r, r, np.asarray(gt.wrench_body, float), None)
