"""NEXT and DF-MLP: the 200 Hz NEXT window is the 50 Hz recipe's, training fits (free-motion torque,
payload weight), checkpoints round-trip through the one format and refuse each other."""

import numpy as np
import pytest

from fwbc.data.checkpoint import CheckpointError
from fwbc.data.stream import read_stream
from fwbc.estimation.learned_baselines import (
    DFMLP,
    GRAVITY,
    DFMLPConfig,
    Next,
    NextConfig,
    next_windows,
    train_dfmlp,
    train_next,
)
from fwbc.runtime.record import record


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("baselines")
    free = [read_stream(record("excite", 5.0, s, d / f"ex{s}", progress=False).stream_path) for s in (1, 2)]
    calib = [read_stream(record("payload", 6.0, s, d / f"pl{s}", progress=False).stream_path) for s in (1, 2)]
    return free, calib


def test_next_window_spans_one_second_in_50_hz_steps():
    x = np.arange(1000, dtype=np.float32)[:, None].repeat(18, axis=1)
    w = next_windows(x, np.array([999, 10]), NextConfig())
    assert w.shape == (2, 50, 18)
    np.testing.assert_array_equal(w[0, :, 0], np.arange(999 - 49 * 4, 1000, 4))  # every 4th 200 Hz sample
    assert w[1, 0, 0] == 0 and w[1, -1, 0] == 10  # clamped at the episode start, current sample last


def test_next_fits_free_motion_and_round_trips(recordings, tmp_path):
    free, _ = recordings
    est = train_next(free, NextConfig(hidden=32, layers=1, steps=300, batch=64), progress=False)
    out = est.run(free[0])
    warm = slice(100, None)  # after the first 0.5 s (the settling arm at the start is not in the window yet)
    tau = free[0]["arm_tau_meas"][warm]
    assert out["valid"].all()
    # it fits the free-motion torque it was trained on (two 5 s recordings are too few to generalise:
    # held-out accuracy is the estimator benchmark's business, docs/estimation.md)
    assert np.abs(out["tau_ext_hat"][warm]).mean() < 0.5 * np.abs(tau - tau.mean(0)).mean()
    again = Next.load(est.save(tmp_path / "next"))
    np.testing.assert_allclose(again.run(free[0])["tau_ext_hat"], out["tau_ext_hat"], atol=1e-5)
    with pytest.raises(CheckpointError, match="'next' checkpoint, not 'df_mlp'"):
        DFMLP.load(tmp_path / "next")


def test_dfmlp_learns_the_payload_weight_and_round_trips(recordings, tmp_path):
    free, calib = recordings
    est = train_dfmlp(free, calib[:1], DFMLPConfig(steps=300), progress=False)
    held = calib[1]
    loaded = np.asarray(held["payload_kg"]) > 0
    f = est.run(held)["force_hat_n"]
    target = np.asarray(held["payload_kg"])[loaded] * GRAVITY
    assert np.abs(f[loaded] - target).mean() < 0.5 * target.mean()  # the load is seen
    assert np.nanmean(est.run(free[1])["force_hat_n"]) < 0.5 * target.mean()  # much less without it
    again = DFMLP.load(est.save(tmp_path / "df"))
    np.testing.assert_allclose(again.run(held)["force_hat_n"], f, atol=1e-4)
