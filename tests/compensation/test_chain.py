"""The compensation chain: streaming equals its batch twin, the generator learns the operator's
support and is bounded, checkpoints round-trip, and the closed loop stays bounded under any load."""

import dataclasses

import numpy as np
import pytest

from fwbc.compensation.chain import CompensationChain, chain_inputs_batch
from fwbc.compensation.generator import Generator, GeneratorConfig, PostureReference, train_generator
from fwbc.compensation.shaper import ShaperConfig
from fwbc.data.stream import read_stream
from fwbc.estimation.replay import samples_from_stream
from fwbc.runtime.record import record


@pytest.fixture(scope="module")
def generator():
    rng = np.random.default_rng(0)
    n = 4000
    x = rng.normal(0, 1, (n, 14)).astype(np.float32)
    x[:, :3] *= 30  # body forces (N)
    cues = np.concatenate([rng.uniform(0, 0.04, (n, 1)), np.abs(x[:, :1]) / 10, rng.normal(0, 0.1, (n, 1))], axis=1)
    target = np.clip(-6.75e-4 * x[:, [0, 1]], -0.1, 0.1)
    target = np.concatenate([target, np.zeros((n, 1))], axis=1).astype(np.float32)
    gen = train_generator(x, cues.astype(np.float32), target, GeneratorConfig(steps=800), progress=False)
    return gen, x, cues, target


def test_generator_learns_and_is_bounded(generator, tmp_path):
    gen, x, cues, target = generator
    pred = gen(x, cues)
    assert np.abs(pred - target).mean() < 0.5 * np.abs(target).mean()
    huge = gen(np.full(14, 1e6, np.float32), np.full(3, 1e6, np.float32))
    assert np.all(np.abs(huge) <= np.array(gen.net.cfg.r_max) + 1e-6)
    single = np.array([gen(x[i], cues[i]) for i in range(50)])  # the NumPy 200 Hz path
    np.testing.assert_allclose(single, pred[:50], atol=1e-5)
    again = Generator.load(gen.save(tmp_path / "gen"))
    np.testing.assert_allclose(again(x[:50], cues[:50]), pred[:50], atol=1e-6)


def test_posture_reference_freezes_during_contact():
    ref = PostureReference(GeneratorConfig(ref_tau_s=0.1, contact_strength_nm=1.0))
    level = np.array([1.0, 0, 0, 0])
    tilted = np.array([np.cos(0.05), 0, np.sin(0.05), 0])  # 0.1 rad pitch
    ref.step(level, np.zeros(3), 0.0)
    for _ in range(200):
        dev = ref.step(tilted, np.zeros(3), 5.0)  # in contact: the tilt stays a deviation
    assert dev[1] == pytest.approx(0.1, abs=1e-6)
    for _ in range(400):
        dev = ref.step(tilted, np.zeros(3), 0.0)  # free: the reference follows
    assert abs(dev[1]) < 1e-3


def test_streaming_chain_equals_batch_twin(generator, tmp_path):
    gen = generator[0]
    st = read_stream(record("push", 3.0, 1, tmp_path, push_n=-30.0, progress=False).stream_path)
    x, cues, ok = chain_inputs_batch(st, st["gt_tau_ext"])
    chain = CompensationChain(gen)
    props = []
    for i, s in enumerate(samples_from_stream(st)):
        props.append(chain.step(s, st["base_cmd_nom"][i], tau_ext_override=st["gt_tau_ext"][i]).proposal)
    batch = np.where(ok[:, None], gen(x, cues), 0.0)
    np.testing.assert_allclose(np.array(props), batch, atol=1e-6)


def test_closed_loop_bounded_and_gt_mode_compensates(generator, tmp_path):
    chain = CompensationChain(generator[0])
    r = record("push", 3.0, 2, tmp_path, push_n=-50.0, compensation="gt", chain=chain, progress=False)
    st = read_stream(r.stream_path)
    assert np.all(np.isfinite(st["base_cmd_exec"]))
    assert np.all(np.abs(st["comp_residual"]) <= np.array(chain.shaper.cfg.r_max) + 1e-9)
    on = st["phase"] == "contact-hold"
    assert np.mean(st["comp_residual"][on][-100:, 0]) > 0.01  # pushed back (−x): drives forward against it
    with pytest.raises(ValueError, match="compensation"):
        record("push", 1.0, 0, tmp_path, compensation="maybe", progress=False)


def test_chain_yields_while_the_body_tips_beyond_the_posture_envelope(generator, tmp_path):
    """The same push stream twice: as recorded the residual supports the push; with the IMU reporting a
    pitch 1.2 x the guard from 1.5 s on (in the push, so the posture reference is frozen level) the chain
    ramps the residual to zero and says why."""
    st = read_stream(record("push", 3.0, 1, tmp_path, push_n=-50.0, progress=False).stream_path)
    pitch = 1.2 * ShaperConfig().posture_guard_rad[1]
    tipped = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    runs = {}
    for name in ("level", "tipped"):
        chain = CompensationChain(generator[0])
        outs = []
        for i, s in enumerate(samples_from_stream(st)):
            if name == "tipped" and s.t_s >= 1.5:
                s = dataclasses.replace(s, imu_quat_wxyz=tipped, imu_gyro=np.zeros(3))
            outs.append(chain.step(s, st["base_cmd_nom"][i], tau_ext_override=st["gt_tau_ext"][i]))
        runs[name] = outs
    k = int(np.flatnonzero(st["phase"] == "contact-hold")[-1])  # the push's last tick (≈ 2.2 s)
    assert runs["level"][k].residual[0] > 0.01 and not runs["level"][k].shaped.gated
    last = runs["tipped"][k]
    assert last.shaped.gated and last.shaped.reason == "posture outside the compensation's envelope"
    assert np.all(last.residual == 0.0)
