"""The degraded ground truth of the estimate-quality sweep: exact at ×0 and no delay, late by whole
ticks, noise with the requested s.d. and lag-one correlation, seeded."""

import numpy as np
import pytest

from fwbc.estimation.degraded import DegradedGroundTruth


class World:
    """A stand-in for the sim's ground truth: τ_ext ramps by 1 N·m per tick on every joint."""

    def __init__(self):
        self.k = 0

    def ground_truth(self):
        class GT:
            pass

        g = GT()
        g.tau_ext_nm = np.full(6, float(self.k))
        return g


def run(est, world, n):
    out = []
    for k in range(n):
        world.k = k
        out.append(est.step(None).tau_ext_nm.copy())
    return np.array(out)


def test_exact_without_noise_or_delay_and_late_by_whole_ticks():
    w = World()
    np.testing.assert_array_equal(run(DegradedGroundTruth(w), w, 50)[:, 0], np.arange(50))
    w = World()
    late = run(DegradedGroundTruth(w, delay_s=0.05), w, 50)  # 50 ms = 10 ticks
    np.testing.assert_array_equal(late[10:, 3], np.arange(40))
    np.testing.assert_array_equal(late[:10, 3], 0)  # the first sample until the buffer fills


def test_noise_has_the_requested_sd_and_correlation_and_is_seeded():
    sd, rho = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), np.array([0.0, 0.5, 0.9, 0.95, 0.99, 0.7])
    w = World()
    make = lambda seed: DegradedGroundTruth(w, noise_scale=2.0, seed=seed, error_sd_nm=sd, error_lag1=rho)  # noqa: E731
    e = run(make(1), w, 40_000) - np.arange(40_000)[:, None]
    np.testing.assert_allclose(e.std(0), 2.0 * sd, rtol=0.15)
    lag1 = [np.corrcoef(e[1:, j], e[:-1, j])[0, 1] for j in range(6)]
    np.testing.assert_allclose(lag1, rho, atol=0.03)
    np.testing.assert_array_equal(run(make(1), w, 100), run(make(1), w, 100))
    assert not np.array_equal(run(make(1), w, 100), run(make(2), w, 100))


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="finite and ≥ 0"):
        DegradedGroundTruth(World(), noise_scale=-1)
    with pytest.raises(ValueError, match="finite and ≥ 0"):
        DegradedGroundTruth(World(), delay_s=float("nan"))
    with pytest.raises(ValueError, match="one value per arm joint"):
        DegradedGroundTruth(World(), error_sd_nm=[0.1, 0.2])
