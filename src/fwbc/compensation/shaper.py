"""Bounded shaping of the base-velocity residual (paper Eqs. 17–19) and its safety gates.

Per 200 Hz tick, from the generator's bounded residual r (Δvx, Δvy, Δωz):
  1. gates: a stale force estimate (older than `max_estimate_age_s`), invalid IMU / load values
     (non-finite or outside physical ranges) or a posture outside the compensation's envelope
     (`posture_guard_rad`, checked by the chain: `posture_within_envelope`) set the *target* to zero;
  2. deadband: |r_i| ≤ db_i → 0, outside shifted by db_i (continuous, no step at the edge);
  3. first-order low-pass with time constant `lpf_tau_s`;
  4. headroom: the target is limited to what the WBC's command limits leave around u_nom;
  5. slew limit: the residual moves toward the target by at most `slew_per_s · Δt` per tick — so a
     gate closing brings it to zero along a ramp, never by a jump;
  6. the final command u = clip(u_nom + r, −limits, limits) is always within the WBC limits.
A non-finite u_nom is replaced by the last finite one (zero at start) and flagged. Everything is
finite for any input (property-tested with hypothesis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwbc.robot.interface import CONTROL_DT_S

# the bound on any base-command residual (vx m/s, vy m/s, ωz rad/s): the generator's output range and
# the shaper's clip; defined here only
RESIDUAL_LIMIT = (0.15, 0.10, 0.30)


@dataclass(frozen=True)
class ShaperConfig:
    r_max: tuple[float, float, float] = RESIDUAL_LIMIT
    deadband: tuple[float, float, float] = (0.005, 0.005, 0.01)
    lpf_tau_s: float = 0.05
    slew_per_s: tuple[float, float, float] = (0.5, 0.5, 1.0)  # residual rate limit
    command_limits: tuple[float, float, float] = (1.0, 0.5, 1.5)  # the WBC's |vx|, |vy|, |ωz| limits
    max_estimate_age_s: float = 0.025
    max_body_force_n: float = 400.0  # |F| beyond this is not physical for this robot
    max_body_moment_nm: float = 200.0
    max_tilt_rad: float = 0.6
    max_rate_rps: float = 10.0
    # the posture envelope the compensation acts in (roll, pitch deviation Δη, rad): 1.5 × the largest
    # deviation in the door demonstrations (9.2°, 5.5°; docs/compensation.md). Beyond it the residual
    # yields (target zero): pushing on against a load the base cannot move tips the body (validation falls)
    posture_guard_rad: tuple[float, float] = (0.24, 0.145)


@dataclass
class ShaperState:
    r: np.ndarray = field(default_factory=lambda: np.zeros(3))
    r_lpf: np.ndarray = field(default_factory=lambda: np.zeros(3))
    u_nom_last: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t_last: float | None = None


@dataclass
class ShaperOutput:
    u_exec: np.ndarray  # (3,) command for the WBC
    residual: np.ndarray  # (3,) the shaped residual r
    gated: bool  # the target was forced to zero this tick
    reason: str


def inputs_valid(cfg: ShaperConfig, wrench_body: np.ndarray, tilt_rad: np.ndarray, rate_rps: np.ndarray) -> bool:
    # plain floats: this runs every 200 Hz tick and NumPy's per-call overhead dominates 3-vectors
    try:
        w = [float(x) for x in np.asarray(wrench_body, dtype=np.float64).reshape(6)]
        t = [float(x) for x in np.asarray(tilt_rad, dtype=np.float64).reshape(-1)]
        g = [float(x) for x in np.asarray(rate_rps, dtype=np.float64).reshape(-1)]
    except ValueError:  # wrong size
        return False
    if not math.isfinite(sum(x * x for x in w) + sum(x * x for x in t) + sum(x * x for x in g)):
        return False  # NaN and ±inf propagate into the sum; finite values too large to square fail too
    return bool(
        math.hypot(w[0], w[1], w[2]) <= cfg.max_body_force_n
        and math.hypot(w[3], w[4], w[5]) <= cfg.max_body_moment_nm
        and all(abs(x) <= cfg.max_tilt_rad for x in t)
        and all(abs(x) <= cfg.max_rate_rps for x in g)
    )


def posture_within_envelope(cfg: ShaperConfig, deviation_rp_rad) -> bool:
    """|Δroll|, |Δpitch| within `posture_guard_rad` (False for a wrong size or anything non-finite: NaN
    compares False). Plain floats, as in `inputs_valid`: it runs every 200 Hz tick."""
    try:
        roll, pitch = (float(x) for x in deviation_rp_rad)
    except (TypeError, ValueError):
        return False
    return abs(roll) <= cfg.posture_guard_rad[0] and abs(pitch) <= cfg.posture_guard_rad[1]


class Shaper:
    def __init__(self, cfg: ShaperConfig | None = None):
        self.cfg = cfg or ShaperConfig()
        self._r_max = np.array(self.cfg.r_max)
        self._db = np.array(self.cfg.deadband)
        self._slew = np.array(self.cfg.slew_per_s)
        self._lim = np.array(self.cfg.command_limits)
        self.reset()

    def reset(self) -> None:
        self.state = ShaperState()

    def step(
        self,
        t_s: float,
        residual: np.ndarray,
        u_nom: np.ndarray,
        estimate_age_s: float,
        inputs_ok: bool = True,
        posture_ok: bool = True,
    ) -> ShaperOutput:
        cfg, st = self.cfg, self.state
        # Δt from the timestamps; a gap, a repeat or garbage falls back to the nominal tick
        dt = CONTROL_DT_S
        t = float(t_s) if _finite(t_s) else None
        if t is not None and st.t_last is not None and 0 < t - st.t_last <= 0.1:
            dt = t - st.t_last
        if t is not None:
            st.t_last = t
        u = np.asarray(u_nom, dtype=np.float64).reshape(-1)
        reason = ""
        if u.shape == (3,) and all(map(math.isfinite, u.tolist())):
            st.u_nom_last = np.minimum(np.maximum(u, -self._lim), self._lim)
        else:
            reason = "u_nom invalid: holding the last finite one"
        u = st.u_nom_last
        r_in = np.asarray(residual, dtype=np.float64).reshape(-1)
        gated = False
        if not (_finite(estimate_age_s) and 0 <= estimate_age_s <= cfg.max_estimate_age_s):
            gated, reason = True, reason or "force estimate stale"
        elif not inputs_ok:
            gated, reason = True, reason or "IMU or load invalid"
        elif not posture_ok:
            gated, reason = True, reason or "posture outside the compensation's envelope"
        elif r_in.shape != (3,) or not all(map(math.isfinite, r_in.tolist())):
            gated, reason = True, reason or "residual invalid"
        if gated:
            target = np.zeros(3)
            st.r_lpf = np.zeros(3)  # restart the filter from zero when the gate reopens
        else:
            r = np.minimum(np.maximum(r_in, -self._r_max), self._r_max)
            r = np.sign(r) * np.maximum(np.abs(r) - self._db, 0.0)
            a = dt / (cfg.lpf_tau_s + dt)
            st.r_lpf = st.r_lpf + a * (r - st.r_lpf)
            target = st.r_lpf
        lo, hi = np.maximum(-self._lim - u, -self._r_max), np.minimum(self._lim - u, self._r_max)
        target = np.minimum(np.maximum(target, lo), hi)
        step = np.minimum(np.maximum(target - st.r, -self._slew * dt), self._slew * dt)
        st.r = np.minimum(np.maximum(st.r + step, -self._r_max), self._r_max)
        u_exec = np.minimum(np.maximum(u + st.r, -self._lim), self._lim)
        return ShaperOutput(u_exec, st.r.copy(), gated, reason)


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False
