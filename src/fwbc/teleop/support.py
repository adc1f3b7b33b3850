"""The demonstrator's body support: the `support` compensation mode (privileged, sim only).

A skilled operator drives against the load so the body does not drift: while the arm is in contact
it corrects the base command by what keeps the body moving as commanded, r = Kp e + Ki ∫e with
e = u_nom − v (x, y of the true body velocity in B; the WBC's gyro PI already holds the yaw rate),
bounded by ±`limit`; out of contact r decays to 0. r = u_exec − u_nom is what the learned
compensation is trained to reproduce from the estimated load (docs/compensation.md). A feed-forward
c·F with the textbook wheel-servo deficit c = R²/(4 k_v) is not used: rolling resistance and the
steering state make the real creep smaller and variable, and a feed-forward that overshoots drives
the body into the contact (measured on the wipe task, docs/tasks.md).
"""

from __future__ import annotations

import numpy as np

from fwbc.compensation.chain import ChainOutput


class BodySupport:
    limit = np.array([0.15, 0.1, 0.0])
    kp = 0.5
    ki_per_s = 4.0
    release_decay = 0.98  # per tick out of contact (≈ 0.25 s time constant)

    def __init__(self, sim, wbc):
        self.dt = 1.0 / sim.control_hz
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(3)

    def residual(self, u_nom: np.ndarray, gt) -> np.ndarray:
        if not gt.contact:
            self.integral *= self.release_decay
            return self.integral.copy()
        w, x, y, z = gt.base_quat_wxyz
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c, s = np.cos(yaw), np.sin(yaw)
        vx, vy = gt.base_vel[0], gt.base_vel[1]
        v_b = np.array([c * vx + s * vy, -s * vx + c * vy, 0.0])
        e = np.asarray(u_nom, float) - v_b
        e[2] = 0.0
        self.integral = np.clip(self.integral + self.ki_per_s * e * self.dt, -self.limit, self.limit)
        return np.clip(self.kp * e + self.integral, -self.limit, self.limit)

    def step(self, u_nom: np.ndarray, gt) -> ChainOutput:
        r = self.residual(u_nom, gt)
        return ChainOutput(np.asarray(u_nom, float) + r, r, r, np.asarray(gt.wrench_body, float), None)
