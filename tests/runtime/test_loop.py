"""The one loop: the live estimator equals the batch estimator on the episode's own stream (no
train/deploy skew), ages are real, a crashing estimator is survived with compensation ramping to
zero along the slew limit, repeated samples are not re-estimated, and MUJOCO_GL is picked."""

import os
import subprocess
import sys

import numpy as np
import pytest

from fwbc.compensation.chain import CompensationChain, chain_inputs_batch
from fwbc.compensation.generator import Generator
from fwbc.data.checkpoint import shipped
from fwbc.data.stream import read_stream
from fwbc.estimation.hsr_force import HSRForce
from fwbc.robot.interface import CONTROL_DT_S
from fwbc.runtime.record import record
from fwbc.sim.config import SensorEffects, SimConfig


def test_live_estimates_equal_batch_on_the_recorded_stream(tmp_path):
    res = record("push", 3.0, 2, tmp_path, push_n=-40.0, compensation="on", progress=False)
    st = read_stream(res.stream_path)
    assert st["est_valid"].all() and np.all(st["est_age_s"] == 0.0)
    batch = HSRForce.load(shipped("hsr_force")).run(st)  # what `fwbc estimator run` computes
    np.testing.assert_allclose(st["tau_ext_hat"], batch["tau_ext_hat"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(st["est_alpha"], batch["alpha"], atol=1e-9, rtol=0)
    # every column is what the live sample held: τ_cmd is the previous tick's command
    # the chain ran live on that estimate: its proposal is the generator's answer to the logged
    # inputs (a standing push: the demonstrations give no support while standing, so it is small)
    x, cues, ok = chain_inputs_batch(st, st["tau_ext_hat"])
    proposal = Generator.load(shipped("generator"))(x[ok], cues[ok])
    assert ok.mean() > 0.9 and np.abs(proposal).max() > 0.0
    np.testing.assert_allclose(st["comp_proposal"][ok], proposal, atol=1e-5)


class CrashingEstimator:
    """Wraps an estimator; raises from `crash_at_s` on (a bug, a lost model, a CUDA error …)."""

    def __init__(self, est, crash_at_s):
        self.est, self.crash_at_s = est, crash_at_s

    def reset(self):
        self.est.reset()

    def step(self, s):
        if s.t_s >= self.crash_at_s:
            raise RuntimeError("estimator died")
        return self.est.step(s)


def test_estimator_crash_ramps_compensation_to_zero_and_the_episode_goes_on(tmp_path):
    chain = CompensationChain.shipped()
    chain.est = CrashingEstimator(chain.est, crash_at_s=2.0)
    # a push the demonstrations support even standing (the residual must exist before the crash)
    res = record("push", 4.0, 2, tmp_path, push_n=-70.0, compensation="on", chain=chain, progress=False)
    st = read_stream(res.stream_path)
    assert res.n_ticks == 800 and not res.fell
    after = st["t_s"] >= 2.0
    assert not st["est_valid"][after].any() and st["est_valid"][~after].all()
    assert all(e.startswith("estimator raised RuntimeError") for e in st["event"][after])
    r = st["comp_residual"]
    assert np.abs(r[~after]).max() > 0.01
    slew = np.array(chain.shaper.cfg.slew_per_s) * CONTROL_DT_S
    assert np.all(np.abs(np.diff(r, axis=0)) <= slew + 1e-12)  # never a jump
    assert np.all(r[st["t_s"] >= 2.5] == 0.0)  # at zero within the ramp time
    assert np.all(np.isfinite(st["base_cmd_exec"]))


def test_sensing_latency_gives_real_ages_and_repeated_samples_are_not_reestimated(tmp_path):
    cfg = SimConfig(sensors=SensorEffects(latency_ticks=2))
    res = record("stand", 0.5, 0, tmp_path, compensation="on", config=cfg, progress=False)
    st = read_stream(res.stream_path)
    # the first sample is handed out three times while the delay line fills
    assert list(st["event"][:3]) == ["", "repeated sample", "repeated sample"]
    np.testing.assert_allclose(st["est_age_s"][3:], 0.010, atol=1e-9)
    assert st["est_valid"].all()


def test_mujoco_gl_is_picked_without_a_display():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    cmd = [sys.executable, "-c", "import fwbc, os; print(os.environ['MUJOCO_GL'])"]
    assert subprocess.run(cmd, env=env, capture_output=True, text=True).stdout.strip() == "egl"
    env["MUJOCO_GL"] = "osmesa"  # a user's choice wins
    assert subprocess.run(cmd, env=env, capture_output=True, text=True).stdout.strip() == "osmesa"


def test_bad_compensation_mode_is_refused(tmp_path):
    with pytest.raises(ValueError, match="compensation"):
        record("stand", 0.1, 0, tmp_path, compensation="maybe", progress=False)


def test_state_holds_the_previous_nominal_command_never_the_supported_one():
    from fwbc.runtime.actors import operator_actor
    from fwbc.runtime.episode import start_task
    from fwbc.runtime.loop import ControlLoop

    task, op_cls, sim, wbc, s = start_task("door", 20000)
    seen = []

    class Frames:
        def on_episode_start(self, loop):
            self.prev = None

        def on_tick(self, d):
            if d.obs is not None and self.prev is not None:
                seen.append((d.obs.state[12:15].copy(), self.prev))
            self.prev = (d.command.base_cmd_nom.copy(), d.base_cmd_exec.copy())

        def on_episode_end(self, loop, res):
            pass

    actor = operator_actor(op_cls(task, wbc), sim, wbc)
    loop = ControlLoop(sim, wbc, actor, world=sim, task=task, subscribers=[Frames()], compensation="support")
    loop.reset(s)
    loop.run(int(task.max_seconds * 200))
    supported = 0
    for state_base, (nom, exe) in seen:
        np.testing.assert_allclose(state_base, nom, atol=1e-6)
        supported += np.abs(exe - nom).max() > 5e-3
    assert supported > 10  # the support was active on frames, and the state did not see it


def test_the_loops_latch_is_the_datasets_over_the_recorded_frames(tmp_path):
    """The door operator grasps the handle by ≈ 8 s: the loop's latch (recorded with each frame)
    equals the dataset's recomputation from the frames' gripper_q, and it has latched."""
    from fwbc.data.collect import MEMORY_KEYS, memory_sequences
    from fwbc.runtime.episode import run_episode

    run_episode("door", 0, 11, tmp_path, cameras=False, max_seconds=10.0)
    with np.load(tmp_path / "frames" / "ep_000000.npz") as fr:
        loop_memory = {n: fr[n] for n in MEMORY_KEYS}
        state = fr["state"]
    for name, seq in memory_sequences(state[:, 6], state[:, 12:15]).items():
        np.testing.assert_allclose(loop_memory[name], seq, rtol=1e-6, atol=1e-6)  # float32 in the dataset
    assert loop_memory["gripper_held"][0] == 0.0 and loop_memory["gripper_held"][-1] == 1.0
    assert 0.0 < loop_memory["gripper_held_age"][-1] < 1.0  # latched less than 10 s ago
