"""The ground truth degraded on purpose: how good must the estimate be? (issue 15, docs/benchmark.md)

`DegradedGroundTruth` stands where HSR-Force stands in the loop (same `reset` / `step(sample)` →
`EstimatorOutput`), so its output feeds both pathways — the policy's force history and the
compensation chain. It reads the simulator's true external joint torque and returns it
- late by `delay_s` (a ring buffer of whole 200 Hz ticks), and
- with noise at `noise_scale` × HSR-Force's measured error: per joint, the error's s.d. and its lag-one
  autocorrelation at 200 Hz (first-order autoregressive, so the noise has the estimator's correlation
  time, not white), both measured by `benchmarks/estimate_error.py` (docs/benchmark/estimate_error.json).
Seeded per episode: the same seed gives the same noise for every variant.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from fwbc.estimation.output import EstimatorOutput
from fwbc.robot.interface import CONTROL_HZ, ProprioSample

# HSR-Force (shipped) minus the ground truth on 6 + 6 operator door and wiping episodes, validation seeds
# (`python benchmarks/estimate_error.py --episodes 6 --json docs/benchmark/estimate_error.json`, "both")
# (the mean of the two tasks' figures). Zero-mean: the error's mean (up to 0.47 N·m on joint 1 at the door)
# is not modelled.
HSR_ERROR_SD_NM = (0.6752, 0.7388, 0.3753, 0.1736, 0.1235, 0.0843)
HSR_ERROR_LAG1 = (0.876, 0.8191, 0.7889, 0.8848, 0.7379, 0.8629)


class DegradedGroundTruth:
    def __init__(
        self,
        world,
        noise_scale: float = 0.0,
        delay_s: float = 0.0,
        seed: int = 0,
        error_sd_nm=HSR_ERROR_SD_NM,
        error_lag1=HSR_ERROR_LAG1,
    ):
        if not (math.isfinite(noise_scale) and noise_scale >= 0 and math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"noise_scale and delay_s must be finite and ≥ 0, got {noise_scale}, {delay_s}")
        self.world, self.noise_scale, self.seed = world, float(noise_scale), int(seed)
        self.delay_ticks = int(round(delay_s * CONTROL_HZ))
        self.sd = np.asarray(error_sd_nm, float)
        self.rho = np.clip(np.asarray(error_lag1, float), 0.0, 0.9999)
        if self.sd.shape != (6,) or self.rho.shape != (6,):
            raise ValueError("error_sd_nm and error_lag1 need one value per arm joint (6)")
        self._innovation_sd = np.sqrt(1.0 - self.rho**2) * self.sd
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed + 90_001)
        self.noise = self.sd * self.rng.standard_normal(6)  # stationary start
        self.past: deque[np.ndarray] = deque(maxlen=self.delay_ticks + 1)

    def step(self, s: ProprioSample) -> EstimatorOutput:
        self.past.append(np.asarray(self.world.ground_truth().tau_ext_nm, float).copy())
        tau = self.past[0]  # the oldest kept: `delay_ticks` ago (fewer at the start)
        if self.noise_scale > 0:
            # AR(1): e_t = ρ e_{t−1} + √(1 − ρ²) σ z keeps the s.d. σ and the lag-one correlation ρ
            self.noise = self.rho * self.noise + self._innovation_sd * self.rng.standard_normal(6)
            tau = tau + self.noise_scale * self.noise
        return EstimatorOutput(tau_ext_nm=tau, alpha=0.0, valid=True)
