"""GMO-SI: generalised momentum observer (Haddadin et al. 2017) on identified arm dynamics.

Floating base: the arm is modelled fixed to B (Pinocchio reduced model, legs/wheels/gripper
locked), with the *apparent* gravity g − a_B = −(accelerometer specific force) in B, so the base's
linear acceleration is included; its angular velocity/acceleration are neglected (docs/estimation.md).

Identification (excitation recordings, free-motion frames): τ = Y(q, q̇, q̈) π + diag(q̈) I_a +
diag(q̇) F_v + diag(tanh(q̇/ε)) F_c + offset, with Pinocchio's `computeJointTorqueRegressor`
(10 inertial parameters per link) and the friction, armature and offset columns added. q, q̇, τ
and the accelerometer are zero-phase low-pass filtered before differentiating q̇. Columns are
scaled to unit norm; the base parameters are the columns a pivoted QR keeps (|R_ii| > 1e-6 |R_00|);
least squares on them.

Observer: because the structural dependencies between regressor columns hold for any arguments,
the momentum p = M q̇ = [Y(q, 0, q̇) − Y(q, 0, 0)] π and n = C q̇ + g = Y(q, q̇, 0) π are computed
with the same base columns and parameters. Ṁ q̇ is a backward difference of M(q) along the path,
Cᵀq̇ − g = Ṁq̇ − n, and
  r_k = K_O (p_k − p_0 − Σ_j (τ_meas,j − τ_f,j + (Cᵀq̇ − g)_j + r_{j−1}) Δt),
so ṙ = K_O (τ_ext − r): r estimates the external joint torque (gt convention), low-passed at K_O.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.signal

from fwbc.data.checkpoint import CheckpointError, config_from, read_checkpoint, save_checkpoint
from fwbc.estimation.features import arm_model
from fwbc.estimation.output import EstimatorOutput
from fwbc.robot.interface import CONTROL_DT_S, CONTROL_HZ, ProprioSample


@dataclass(frozen=True)
class GMOConfig:
    observer_gain_per_s: float = 25.0
    coulomb_eps_rps: float = 0.02
    filter_hz: float = 12.0
    acc_filter_hz: float = 10.0  # causal low-pass of the accelerometer in the observer
    rank_tol: float = 1e-6
    subsample: int = 2


class ArmRegressor:
    def __init__(self, eps: float = 0.02):
        self.model, self.data = arm_model()
        self.eps = eps
        self.n_inertial = 10 * 6

    def rigid(self, q, v, a, gravity_b) -> np.ndarray:
        self.model.gravity.linear = np.asarray(gravity_b, dtype=np.float64)
        return pin.computeJointTorqueRegressor(self.model, self.data, q, v, a).copy()

    def full(self, q, v, a, gravity_b) -> np.ndarray:
        """(6, 60 + 24) regressor with armature, viscous, Coulomb and offset columns."""
        return np.hstack(
            [self.rigid(q, v, a, gravity_b), np.diag(a), np.diag(v), np.diag(np.tanh(v / self.eps)), np.eye(6)]
        )


def _lowpass(x: np.ndarray, hz: float, fs: float = CONTROL_HZ) -> np.ndarray:
    b, a = scipy.signal.butter(2, hz / (fs / 2))
    return scipy.signal.filtfilt(b, a, x, axis=0)


@dataclass
class IdentifiedModel:
    base_columns: np.ndarray  # indices into the full regressor
    params: np.ndarray  # base parameters (on the scaled columns)
    column_scale: np.ndarray
    rmse_nm: float
    rank: int


def identify(
    streams: list[dict[str, np.ndarray]], masks: list[np.ndarray], cfg: GMOConfig | None = None
) -> IdentifiedModel:
    cfg = cfg or GMOConfig()
    reg = ArmRegressor(cfg.coulomb_eps_rps)
    rows, taus = [], []
    for st, mask in zip(streams, masks, strict=True):
        q = _lowpass(st["arm_q"], cfg.filter_hz)
        v = _lowpass(st["arm_dq"], cfg.filter_hz)
        a = np.gradient(v, CONTROL_DT_S, axis=0)
        tau = _lowpass(st["arm_tau_meas"], cfg.filter_hz)
        g_b = -_lowpass(st["imu_acc"], cfg.filter_hz)
        idx = np.flatnonzero(mask)
        idx = idx[(idx > 20) & (idx < len(q) - 20)][:: cfg.subsample]  # away from filter edges
        for k in idx:
            rows.append(reg.full(q[k], v[k], a[k], g_b[k]))
            taus.append(tau[k])
    if not rows:
        raise ValueError("identify: no free-motion frames")
    w = np.vstack(rows)
    y = np.concatenate(taus)
    scale = np.linalg.norm(w, axis=0)
    scale[scale == 0] = 1.0
    ws = w / scale
    _, r, piv = scipy.linalg.qr(ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > cfg.rank_tol * diag[0]))
    base = np.sort(piv[:rank])
    params, *_ = np.linalg.lstsq(ws[:, base], y, rcond=None)
    rmse = float(np.sqrt(np.mean((ws[:, base] @ params - y) ** 2)))
    return IdentifiedModel(base, params, scale, rmse, rank)


IDENTIFICATION = "identification.json"  # the identified base parameters (side file of the checkpoint)


class GMOSI:
    name = "gmo_si"

    def __init__(self, ident: IdentifiedModel, cfg: GMOConfig | None = None):
        self.cfg = cfg or GMOConfig()
        self.ident = ident
        self.reg = ArmRegressor(self.cfg.coulomb_eps_rps)
        b = ident.base_columns
        self._theta = ident.params / ident.column_scale[b]  # parameters on unscaled columns
        self._b = b
        bl, al = scipy.signal.butter(1, self.cfg.acc_filter_hz / 100.0)
        self._acc_b, self._acc_a = bl, al
        self.reset()

    def _cols(self, y: np.ndarray) -> np.ndarray:
        return y[:, self._b] @ self._theta

    def _momentum(self, q, v) -> np.ndarray:
        z = np.zeros(6)
        g = np.zeros(3)
        y = self.reg.full(q, z, v, g) - self.reg.full(q, z, z, g)  # M(q) v (incl. armature), no friction
        y[:, -18:] = 0.0  # friction and offset columns do not belong to the momentum
        return self._cols(y)

    def reset(self) -> None:
        self._p0 = None
        self._integral = np.zeros(6)
        self._r = np.zeros(6)
        self._q_prev = None
        self._acc_zi = None

    def step(self, s: ProprioSample) -> EstimatorOutput:
        try:
            s.validate()
        except ValueError:
            return EstimatorOutput(np.full(6, np.nan), float("nan"), False)
        q, v = np.asarray(s.arm_q, float), np.asarray(s.arm_dq, float)
        if self._acc_zi is None:
            self._acc_zi = scipy.signal.lfilter_zi(self._acc_b, self._acc_a)[:, None] * s.imu_acc[None, :]
        acc, self._acc_zi = scipy.signal.lfilter(self._acc_b, self._acc_a, s.imu_acc[None, :], axis=0, zi=self._acc_zi)
        g_b = -acc[0]
        p = self._momentum(q, v)
        z = np.zeros(6)
        full_n = self.reg.full(q, v, z, g_b)  # C q̇ + g + friction + offset (a = 0)
        n = self._cols(np.hstack([full_n[:, :-24], np.zeros((6, 24))]))
        fric = self._cols(np.hstack([np.zeros((6, full_n.shape[1] - 18)), full_n[:, -18:]]))
        if self._q_prev is None:
            self._p0 = p
            self._q_prev = q
        mdot_v = (p - self._momentum(self._q_prev, v)) / CONTROL_DT_S
        self._q_prev = q
        beta = mdot_v - n  # Cᵀq̇ − g
        self._integral += (np.asarray(s.arm_tau_meas, float) - fric + beta + self._r) * CONTROL_DT_S
        self._r = self.cfg.observer_gain_per_s * (p - self._p0 - self._integral)
        return EstimatorOutput(self._r.copy(), 0.0, True)

    def run(self, st: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        from fwbc.estimation.replay import samples_from_stream

        self.reset()
        outs = [self.step(s) for s in samples_from_stream(st)]
        return {
            "tau_ext_hat": np.array([o.tau_ext_nm for o in outs]),
            "alpha": np.zeros(len(outs)),
            "valid": np.array([o.valid for o in outs]),
        }

    # ---- checkpoints (fwbc.data.checkpoint): config.json + identification.json (no tensors)
    def save(self, path: str | os.PathLike) -> Path:
        ident = {
            "base_columns": self.ident.base_columns.tolist(),
            "params": self.ident.params.tolist(),
            "column_scale": self.ident.column_scale.tolist(),
            "rmse_nm": self.ident.rmse_nm,
            "rank": self.ident.rank,
        }
        return save_checkpoint(path, self.name, asdict(self.cfg), side={IDENTIFICATION: ident})

    @classmethod
    def load(cls, path: str | os.PathLike) -> GMOSI:
        ck = read_checkpoint(path, cls.name, tensors=False, side=(IDENTIFICATION,))
        d = ck.side[IDENTIFICATION]
        try:
            ident = IdentifiedModel(
                np.array(d["base_columns"]), np.array(d["params"]), np.array(d["column_scale"]), d["rmse_nm"], d["rank"]
            )
        except (KeyError, TypeError) as e:
            raise CheckpointError(f"{ck.folder / IDENTIFICATION}: incomplete ({e!r})") from e
        return cls(ident, config_from(GMOConfig, ck.config, ck.folder))
