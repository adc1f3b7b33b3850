"""HSR-Force: streaming = batch, checkpoints (no pickle) round-trip and refuse foreign ones, the
TorchScript export matches, bad samples are flagged, and training actually fits free motion."""

import json
import math

import numpy as np
import pytest
import torch

from fwbc.data.stream import read_stream
from fwbc.estimation.hsr_force import (
    SIGMA_FLOOR_NM,
    CheckpointError,
    HSRForce,
    HSRForceConfig,
    export_torchscript,
    gate,
    load_episodes,
    normalised_residual,
    train_hsr_force,
)
from fwbc.estimation.replay import samples_from_stream
from fwbc.runtime.record import record


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("hsr")
    train = [record("excite", 6.0, s, d / f"tr{s}", progress=False).stream_path for s in (1, 2)]
    val = [record("excite", 4.0, 3, d / "val", progress=False).stream_path]
    touch = record("touch", 6.0, 4, d / "touch", progress=False).stream_path
    cfg = HSRForceConfig(hidden=48, steps=300, batch=8, chunk_ticks=200, burn_in_ticks=50, seed=0)  # small, fast fit
    est = train_hsr_force(train, val, cfg, progress=False)
    return est, read_stream(val[0]), read_stream(touch), d


def test_training_fits_free_motion(trained):
    est, val, _, _ = trained
    out = est.run(val)
    warm = slice(50, None)  # after the first 0.25 s (the experts start from a cold state)
    raw = np.abs(val["arm_tau_meas"][warm] - val["arm_tau_meas"][warm].mean(0)).mean()
    assert np.abs(out["tau_ext_hat"][warm]).mean() < 0.7 * raw  # well below predicting the mean torque
    assert 0 < est.z_lo < est.z_hi


def test_gate_thresholds_are_free_motion_statistics_and_speed_aware(trained):
    est, val, _, d = trained
    # z_lo is the 95th percentile of the normalised residual on the held-back free-motion frames
    (e,) = load_episodes(sorted((d / "val").rglob("*.parquet")))
    _, ts = est.experts(e["stream"])
    z = normalised_residual(
        (e["tau"] - ts)[e["mask"]], np.linalg.norm(val["arm_dq"], axis=1)[e["mask"]], est.gate_scale
    )
    assert abs(np.mean(z > est.z_lo) - (1 - est.cfg.gate_quantile)) < 2 / len(z)
    assert math.isclose(est.z_hi, est.cfg.gate_hi_factor * est.z_lo)
    # σ_j(v) = max(a_j + b_j v, floor) is the expert's free-motion spread: the fitted line may cross
    # zero at rest (a_j < 0), the floor keeps σ positive; it never falls with speed (b_j ≥ 0), so the
    # same residual counts for less in fast motion wherever the fitted spread grows with speed
    sigma0 = np.maximum(est.gate_scale[:, 0], SIGMA_FLOOR_NM)
    assert np.all(sigma0 >= SIGMA_FLOOR_NM) and np.all(est.gate_scale[:, 1] >= 0)
    r = 3 * est.z_lo * sigma0 / np.sqrt(6)  # ‖r ⊘ σ(0)‖ = 3 z_lo: far outside free motion at rest
    at_rest, fast = (normalised_residual(r, v, est.gate_scale) for v in (0.0, 2.0))
    assert at_rest > est.z_hi and gate(at_rest, est.z_lo, est.z_hi) == 1.0
    assert (fast < at_rest) == bool(np.any(est.gate_scale[:, 1] > 0))


def test_acceleration_feature_streaming_equals_batch_and_tracks():
    from fwbc.estimation.features import ACC_LPF_BETA, CONTROL_DT_S, accel_estimate, accel_step

    t = np.arange(400) * CONTROL_DT_S
    w = 2 * np.pi * 1.0  # 1 Hz, well inside the 15 Hz filter
    dq = np.sin(w * t)[:, None] * np.linspace(0.5, 2.0, 6)[None]  # q̇ (rad/s)
    batch = accel_estimate(dq)
    ddq, prev, stream = None, None, []
    for row in dq:
        ddq = accel_step(row, prev, ddq)
        prev = row
        stream.append(ddq)
    np.testing.assert_allclose(np.array(stream), batch, atol=1e-12)
    assert np.all(batch[0] == 0)
    gains = np.linspace(0.5, 2.0, 6)
    # discrete first-order lag β/(1 − β) ticks, plus half a tick for the backward difference
    lag_s = CONTROL_DT_S * (ACC_LPF_BETA / (1 - ACC_LPF_BETA) + 0.5)
    lagged = np.interp(t - lag_s, t, w * np.cos(w * t))[:, None] * gains[None]
    np.testing.assert_allclose(batch[100:], lagged[100:], atol=0.01 * w * gains.max())  # 1 % of the amplitude


def test_streaming_equals_batch(trained):
    est, _, touch, _ = trained
    batch = est.run(touch)
    est.reset()
    outs = [est.step(s) for s in samples_from_stream(touch)]
    np.testing.assert_allclose(np.array([o.tau_ext_nm for o in outs]), batch["tau_ext_hat"], atol=1e-9)
    np.testing.assert_allclose(np.array([o.alpha for o in outs]), batch["alpha"], atol=1e-9)


def test_streaming_equals_batch_with_a_delayed_torque_history(trained):
    est, _, touch, _ = trained
    import dataclasses

    from fwbc.estimation.hsr_force import HSRForce

    delayed = HSRForce(est.net)
    delayed.cfg = dataclasses.replace(est.cfg, hist_delay_ticks=7)  # same weights, 35 ms late torque input
    delayed.reset()
    batch = delayed.run(touch)
    outs = [delayed.step(s) for s in samples_from_stream(touch)]
    np.testing.assert_allclose(np.array([o.tau_ext_nm for o in outs]), batch["tau_ext_hat"], atol=1e-9)
    assert not np.allclose(batch["tau_ext_hat"], est.run(touch)["tau_ext_hat"])


def test_bad_samples_are_flagged_and_do_not_poison_the_state(trained):
    est, _, touch, _ = trained
    samples = list(samples_from_stream(touch))[:50]
    est.reset()
    ref = [est.step(s).tau_ext_nm for s in samples]
    est.reset()
    got = []
    for i, s in enumerate(samples):
        if i == 20:
            bad = samples_from_stream({k: v[i : i + 1] for k, v in touch.items()}).__next__()
            bad.arm_tau_meas = np.array([np.nan, 0, 0, 0, 0, 0])
            o = est.step(bad)
            assert not o.valid and np.all(np.isnan(o.tau_ext_nm))
        got.append(est.step(s).tau_ext_nm)
    np.testing.assert_allclose(got, ref, atol=1e-12)
    st = {k: v.copy() for k, v in touch.items()}
    st["imu_gyro"][30] = np.inf
    out = est.run(st)
    assert not out["valid"][30] and np.all(np.isnan(out["tau_ext_hat"][30])) and out["valid"][31]
    s = samples[0]
    s.leg_q = s.leg_q[:11]  # a missing joint
    assert not est.step(s).valid


def test_checkpoint_roundtrip_and_foreign_checkpoints(trained, tmp_path):
    est, _, touch, _ = trained
    path = est.save(tmp_path / "ck")
    assert {p.name for p in path.iterdir()} == {"config.json", "model.safetensors", "normalization.json"}
    again = HSRForce.load(path)
    np.testing.assert_allclose(again.run(touch)["tau_ext_hat"], est.run(touch)["tau_ext_hat"], atol=1e-5)
    cfg = json.loads((path / "config.json").read_text())
    cfg["robot"] = "another_robot"
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="another_robot"):
        HSRForce.load(path)
    with pytest.raises(CheckpointError, match="missing"):
        HSRForce.load(tmp_path / "nothing")
    est.save(tmp_path / "ck2")
    (tmp_path / "ck2" / "model.safetensors").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="unreadable"):
        HSRForce.load(tmp_path / "ck2")


def test_torchscript_export_matches_streaming(trained, tmp_path):
    est, _, touch, _ = trained
    mod = torch.jit.load(str(export_torchscript(est, tmp_path / "hsr.pt")))
    h = [torch.zeros(1, est.cfg.hidden) for _ in range(4)]
    est.reset()
    from fwbc.estimation.features import accel_step, features_from_sample

    prev, dq_prev, ddq = touch["arm_tau_meas"][0], None, None
    for s in list(samples_from_stream(touch))[:200]:
        ref = est.step(s)
        ddq = accel_step(s.arm_dq, dq_prev, ddq)
        xh, xs = features_from_sample(s, prev, ddq)
        prev, dq_prev = s.arm_tau_meas, np.asarray(s.arm_dq, dtype=np.float64)
        with torch.no_grad():
            tau, alpha, *h = mod(
                torch.from_numpy(xh)[None],
                torch.from_numpy(xs)[None],
                torch.tensor(s.arm_tau_meas, dtype=torch.float32)[None],
                *h,
            )
        np.testing.assert_allclose(tau[0].numpy(), ref.tau_ext_nm, atol=2e-3)
        assert abs(float(alpha) - ref.alpha) < 2e-3


def test_gate_is_bounded_and_monotone():
    r = np.linspace(-1, 10, 200)
    a = gate(r, 1.0, 3.0)
    assert a.min() == 0.0 and a.max() == 1.0 and np.all(np.diff(a) >= 0)
    assert math.isclose(float(gate(2.0, 1.0, 3.0)), 0.5)
