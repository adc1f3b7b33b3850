"""Joint residual torques → wrench at E (damped least squares) → the same load about B's origin.

τ = Jᵀ w with J the arm columns of E's Jacobian in E (rows [linear; angular]) and w = [f; m] in E.
The linear rows are scaled by a length L first (J_s = [J_lin / L; J_ang], w_s = [L f; m], so that
J_sᵀ w_s = τ) to make N and N·m comparable, and the solve uses one SVD of J_s:
w_s = U diag(σ / (σ² + λ²)) Vᵀ τ, with the damping λ switched on only near singularities
(λ² = λ_max² (1 − (σ_min/σ₀)²) when σ_min < σ₀, else 0), so the projection is exact away from
them and bounded near them. Wrench components in null(Jᵀ) produce no joint torque and are
shrunk to zero. σ_min and the condition number are reported; frames with σ_min < σ₀ are flagged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fwbc.robot.description import ARM_JOINT_NAMES
from fwbc.robot.pin_model import PinRobot


@dataclass(frozen=True)
class WrenchProjectionConfig:
    length_scale_m: float = 0.4
    singular_threshold: float = 0.04  # σ₀, on the scaled Jacobian
    max_damping: float = 0.04  # λ_max


@dataclass
class WrenchEstimate:
    wrench: np.ndarray  # (6,) [f (N), m (N·m)] in the Jacobian's frame, about its origin
    sigma_min: float
    condition: float
    near_singular: bool


def dls_wrench(jac: np.ndarray, tau_nm: np.ndarray, cfg: WrenchProjectionConfig | None = None) -> WrenchEstimate:
    cfg = cfg or WrenchProjectionConfig()
    jac = np.asarray(jac, dtype=np.float64)
    tau = np.asarray(tau_nm, dtype=np.float64)
    if jac.ndim != 2 or jac.shape[0] != 6 or tau.shape != (jac.shape[1],):
        raise ValueError(f"dls_wrench: jac must be (6, n) and tau (n,), got {jac.shape} and {tau.shape}")
    length = cfg.length_scale_m
    scale = np.array([1 / length] * 3 + [1.0] * 3)
    u, sig, vt = np.linalg.svd(jac * scale[:, None], full_matrices=False)  # J_s = U diag(σ) Vᵀ
    sigma_min = float(sig[-1])
    lam2 = 0.0
    if sigma_min < cfg.singular_threshold:
        lam2 = cfg.max_damping**2 * (1.0 - (sigma_min / cfg.singular_threshold) ** 2)
    w = (u @ ((sig / (sig * sig + lam2)) * (vt @ tau))) * scale  # unscale: f = f_s / L; λ² > 0 whenever σ_min = 0
    cond = float(sig[0] / sigma_min) if sigma_min > 0 else float("inf")
    return WrenchEstimate(w, sigma_min, cond, sigma_min < cfg.singular_threshold)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~10 µs on 3-vectors; this runs every 200 Hz tick
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def transform_wrench(rot_ab: np.ndarray, p_ab_m: np.ndarray, wrench_b: np.ndarray) -> np.ndarray:
    """Re-express a wrench given in frame b about b's origin in frame a about a's origin.

    (rot_ab, p_ab) is b's placement in a. f_a = R f_b; m_a = R m_b + p × f_a — Pinocchio's
    `SE3(R, p).act(Force)` (tests/interaction/test_wrench.py checks they agree)."""
    w = np.asarray(wrench_b, dtype=np.float64)
    f_a = rot_ab @ w[:3]
    out = np.empty(6)
    out[:3] = f_a
    out[3:] = rot_ab @ w[3:] + _cross(np.asarray(p_ab_m, dtype=np.float64), f_a)
    return out


class WrenchProjector:
    """τ̂_ext (arm, 6) + arm q → (wrench_ee in E, wrench_body in B, diagnostics), per 200 Hz tick.

    The arm's kinematics relative to B depend on the arm angles only (Pinocchio, base at identity).
    """

    def __init__(self, cfg: WrenchProjectionConfig | None = None, pin_robot: PinRobot | None = None):
        self.cfg = cfg or WrenchProjectionConfig()
        self.pr = pin_robot or PinRobot.build()
        self._q = pin.neutral(self.pr.model)
        self._q_arm = np.array([self.pr.joint_q_index(n) for n in ARM_JOINT_NAMES])
        self._v_arm = self.pr.arm_v_idx

    def ee_jacobian_and_placement(self, arm_q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J (6×6) of E in E for the arm joints, R_BE, p_BE)."""
        mdl, data = self.pr.model, self.pr.data
        self._q[self._q_arm] = arm_q
        fid = self.pr.ee_frame_id
        pin.computeJointJacobians(mdl, data, self._q)  # includes forward kinematics
        placement = pin.updateFramePlacement(mdl, data, fid)
        jac = pin.getFrameJacobian(mdl, data, fid, pin.LOCAL)[:, self._v_arm]
        return jac, placement.rotation.copy(), placement.translation.copy()

    def step(self, arm_q: np.ndarray, tau_ext_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray, WrenchEstimate]:
        tau = np.asarray(tau_ext_nm, dtype=np.float64)
        q = np.asarray(arm_q, dtype=np.float64)
        if tau.shape != (6,) or q.shape != (6,):
            raise ValueError(f"WrenchProjector.step: arm_q and tau_ext must be (6,), got {q.shape}, {tau.shape}")
        if not math.isfinite(float(tau @ tau + q @ q)):  # finite iff every element is
            nan6 = np.full(6, np.nan)
            return nan6, nan6.copy(), WrenchEstimate(nan6.copy(), float("nan"), float("nan"), True)
        jac, rot, pos = self.ee_jacobian_and_placement(q)
        est = dls_wrench(jac, tau, self.cfg)
        return est.wrench, transform_wrench(rot, pos, est.wrench), est

    def batch(self, arm_q: np.ndarray, tau_ext_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The batch twin over a recording: (wrench_ee (T, 6), wrench_body (T, 6)), NaN rows where
        the input is not finite. The one per-tick projection loop (metrics, `fwbc estimator run`,
        the generator's training inputs)."""
        q, tau = np.asarray(arm_q, dtype=np.float64), np.asarray(tau_ext_nm, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 6 or tau.shape != q.shape:
            raise ValueError(f"WrenchProjector.batch: arm_q and tau_ext must be (T, 6), got {q.shape}, {tau.shape}")
        w_ee, w_body = np.full((len(q), 6), np.nan), np.full((len(q), 6), np.nan)
        for i in range(len(q)):
            w_ee[i], w_body[i], _ = self.step(q[i], tau[i])
        return w_ee, w_body
