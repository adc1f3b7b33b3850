"""Chunk execution: time-aligned, interpolated, held (never extrapolated) past the chunk; a slow
policy acts late; the query cadence follows n_action_steps; broken chunks are not executed."""

import numpy as np
import pytest

from fwbc.control.wbc import WBC
from fwbc.runtime.actors import GRIPPER_DIM, CheckpointEnsemble, ChunkExecutor, PolicyActor, action_to_command
from fwbc.runtime.observation import N_ACTION, PolicyObservation
from fwbc.runtime.spec import PolicySpec, PolicySpecError

DT = 1 / 200


def ramp_chunk(h=15, start=0.0):
    """Chunk whose every dimension equals start + i (action i)."""
    return np.repeat((start + np.arange(h, dtype=float))[:, None], N_ACTION, axis=1)


def test_interpolates_between_actions_and_holds_past_the_end():
    ex = ChunkExecutor(fps=15, n_action_steps=8)
    ex.reset(np.full(N_ACTION, -1.0))
    a, src = ex.action_at(0.0)
    assert np.all(a == -1.0) and src.startswith("hold")  # before any chunk: the hold action
    ex.push(ramp_chunk(), t_obs_s=0.0, t_ready_s=0.0)
    for t in (0.0, 0.05, 0.2, 0.5):
        a, _ = ex.action_at(t)
        assert a[0] == pytest.approx(t * 15)  # u = (t - t_obs)·fps, linear between actions
    a, src = ex.action_at(14 / 15 + 0.15)
    assert a[0] == 14.0 and "used up" in src  # the last action is held, not extrapolated …
    assert a[7] == pytest.approx(14.0 * 0.5)  # … except the base command, which ramps to zero over 0.3 s
    a, _ = ex.action_at(5.0)
    assert a[0] == 14.0 and np.all(a[7:10] == 0.0)


def test_latency_skips_actions_whose_time_passed():
    ex = ChunkExecutor(fps=15, n_action_steps=8)
    ex.reset(np.zeros(N_ACTION))
    ex.push(ramp_chunk(), t_obs_s=1.0, t_ready_s=1.2)  # 200 ms inference
    a, src = ex.action_at(1.1)
    assert np.all(a == 0.0) and src.startswith("hold")  # not arrived yet
    a, _ = ex.action_at(1.2)
    assert a[0] == pytest.approx(0.2 * 15)  # arrives late and starts at the action meant for now
    with pytest.raises(ValueError, match="chunk must be"):
        ex.push(np.zeros((15, 3)), 0.0, 0.0)


def test_temporal_ensemble_weights_the_covering_chunks_as_act_does():
    m = 0.5
    ex = ChunkExecutor(fps=15, n_action_steps=8, ensemble_decay=m)
    assert ex.n_action_steps == 1  # a chunk every frame
    ex.reset(np.zeros(N_ACTION))
    ex.push(ramp_chunk(start=0.0), t_obs_s=0.0, t_ready_s=0.0)
    a, _ = ex.action_at(0.0)
    assert a[0] == pytest.approx(0.0)  # one chunk: plain execution
    ex.push(ramp_chunk(start=100.0), t_obs_s=1 / 15, t_ready_s=1 / 15)
    a, src = ex.action_at(2 / 15)
    # the old chunk at u = 2 (value 2), the new one at u = 1 (value 101); weights 1 and e^-m
    w = np.exp(-m)
    assert a[0] == pytest.approx((2.0 + w * 101.0) / (1 + w)) and "ensemble of 2" in src
    # once the old chunk no longer covers t it drops out (u ≥ 14 for it, 13 for the new one)
    a, src = ex.action_at(14 / 15 + 0.01)
    assert a[0] == pytest.approx(100.0 + 13 + 0.15) and "ensemble of 1" in src
    with pytest.raises(ValueError, match="finite"):
        ChunkExecutor(ensemble_decay=float("nan"))


def test_temporal_ensemble_with_equal_chunks_is_plain_execution():
    plain, ens = ChunkExecutor(fps=15), ChunkExecutor(fps=15, ensemble_decay=0.01)
    for ex in (plain, ens):
        ex.reset(np.zeros(N_ACTION))
    for k in range(5):  # the same trajectory, re-predicted every frame
        t = k / 15
        for ex in (plain, ens):
            ex.push(ramp_chunk(start=float(k)), t_obs_s=t, t_ready_s=t)
        for dt in (0.0, 0.03):
            assert ens.action_at(t + dt)[0] == pytest.approx(plain.action_at(t + dt)[0])


def make_actor(latency_s, n_action_steps=8, chunk=None, temporal_ensemble=None, arm_speed_limit_rps=None):
    calls = []

    def infer(obs):
        calls.append(obs.t_s)
        return ramp_chunk() if chunk is None else chunk

    spec = PolicySpec("pi05_force", None, (), 16, 16, 15, n_action_steps, 15, "none")
    kw = {
        "latency_s": latency_s,
        "n_action_steps": n_action_steps,
        "temporal_ensemble": temporal_ensemble,
        "arm_speed_limit_rps": arm_speed_limit_rps,
    }
    actor = PolicyActor(infer, spec, WBC(), 0.04, **kw)
    actor.reset(np.zeros(N_ACTION))
    return actor, calls


def run_frames(actor, seconds):
    out = []
    n_frames = 0
    for k in range(int(seconds * 200)):
        t = k * DT
        obs = None
        if k >= n_frames * 200 / 15:
            obs = PolicyObservation(t, k, np.zeros(16, np.float32), "")
            n_frames += 1
        out.append(actor.tick(k, t, None, obs))
    return out


def test_queries_every_n_action_steps_frames_and_models_latency():
    actor, calls = make_actor(latency_s=0.0, n_action_steps=5)
    run_frames(actor, 2.0)
    gaps = np.diff(calls) * 15
    assert np.allclose(gaps, 5, atol=0.1)  # one query per 5 frames
    slow, calls_slow = make_actor(latency_s=0.25, n_action_steps=8)
    run_frames(slow, 3.0)
    q = slow.queries
    assert all(abs(x["t_ready_s"] - x["t_obs_s"] - 0.25) < DT for x in q)
    # the next query goes out ceil(0.25·15) = 4 frames early, so chunks overlap instead of running dry
    assert np.allclose(np.diff(calls_slow)[1:] * 15, 8 - 4, atol=0.1)
    ens, calls_ens = make_actor(latency_s=0.0, n_action_steps=8, temporal_ensemble=0.01)
    out = run_frames(ens, 1.0)
    assert np.allclose(np.diff(calls_ens) * 15, 1, atol=0.1)  # temporal ensembling: a query every frame
    assert out[-1].action_source.startswith("ensemble of")


def test_arm_speed_limit_turns_a_chunk_switch_into_a_ramp():
    # every chunk holds joint 1 at 0.5 rad, from rest at 0: unlimited, the target steps there in one tick
    chunk = np.zeros((15, N_ACTION))
    chunk[:, 0] = 0.5
    chunk[:, 7] = 0.2  # base command: not rate-limited here (the base has its own shaping)
    free = [tc.cmd.arm_q_target[0] for tc in run_frames(make_actor(0.0, chunk=chunk)[0], 0.5)]
    assert free[0] == pytest.approx(0.5)
    actor, _ = make_actor(0.0, chunk=chunk, arm_speed_limit_rps=2.0)
    out = run_frames(actor, 0.5)
    q1 = np.array([tc.cmd.arm_q_target[0] for tc in out])
    assert np.max(np.abs(np.diff(np.r_[0.0, q1]))) <= 2.0 * DT + 1e-12
    assert q1[int(0.25 / DT) - 1] == pytest.approx(0.5)  # 0.5 rad at 2 rad/s: there after 0.25 s, then held
    assert q1[-1] == pytest.approx(0.5)
    assert out[0].cmd.base_vel_cmd[0] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="arm_speed_limit_rps"):
        make_actor(0.0, arm_speed_limit_rps=0.0)


def test_non_finite_chunk_is_not_executed():
    bad = ramp_chunk()
    bad[:, 0] = np.nan
    actor, _ = make_actor(latency_s=0.0, chunk=bad)
    out = run_frames(actor, 0.2)
    assert all(np.all(np.isfinite(tc.cmd.arm_q_target)) for tc in out)
    assert out[-1].action_source == "hold: non-finite action"


def test_action_to_command_clips_to_joint_and_stroke_limits():
    wbc = WBC()
    lo, hi = wbc.arm_q_limits
    cmd = action_to_command(np.full(N_ACTION, 1e3), wbc, 0.04)
    assert np.allclose(cmd.arm_q_target, hi) and cmd.gripper_q_target == 0.04
    cmd = action_to_command(np.full(N_ACTION, -1e3), wbc, 0.04)
    assert np.allclose(cmd.arm_q_target, lo) and cmd.gripper_q_target == 0.0


class _Member:
    def __init__(self, chunk, spec):
        self.chunk, self.spec, self.resets = chunk, spec, 0

    def __call__(self, obs):
        return self.chunk

    def reset(self):
        self.resets += 1


def test_checkpoint_ensemble_averages_arm_and_base_and_votes_the_gripper():
    spec = PolicySpec("pi05_force", None, (), 22, N_ACTION, 15, 15, 15, "estimated")
    chunks = [np.full((15, N_ACTION), v) for v in (0.0, 1.0, 5.0)]
    for c, g in zip(chunks, (0.04, 0.0, 0.0), strict=True):
        c[:, GRIPPER_DIM] = g  # two members close, one is open: the majority closes
    ens = CheckpointEnsemble([_Member(c, spec) for c in chunks])
    out = ens(PolicyObservation(0.0, 0, np.zeros(16, np.float32), ""))
    assert out.shape == (15, N_ACTION)
    assert np.allclose(np.delete(out, GRIPPER_DIM, axis=1), 2.0)  # mean of 0, 1, 5
    assert np.all(out[:, GRIPPER_DIM] == 0.0)
    ens.reset()
    assert all(m.resets == 1 for m in ens.members)
    other = PolicySpec("pi05_force", None, (), 22, N_ACTION, 15, 15, 15, "none")
    with pytest.raises(PolicySpecError, match="disagree"):
        CheckpointEnsemble([_Member(chunks[0], spec), _Member(chunks[1], other)])
    with pytest.raises(ValueError, match="at least two"):
        CheckpointEnsemble([_Member(chunks[0], spec)])


def test_ensemble_of_one_checkpoint_twice_drives_as_that_checkpoint(tmp_path):
    from fwbc.runtime.episode import make_policy, rollout

    two = make_policy("tiny_estimated&tiny_estimated")
    assert isinstance(two, CheckpointEnsemble) and two.spec == make_policy("tiny_estimated").spec
    kw = dict(latency_ms=50, max_seconds=1.0)
    one_r = rollout("tiny_estimated", "door", 3, tmp_path / "one", **kw)
    two_r = rollout("tiny_estimated&tiny_estimated", "door", 3, tmp_path / "two", **kw)
    a, b = (np.load(r["frames"])["chunk_actions"] for r in (one_r, two_r))
    assert a.shape == b.shape and len(a) >= 2
    np.testing.assert_allclose(a, b, atol=1e-5)  # each member draws the single policy's noise
    with pytest.raises(PolicySpecError, match="disagree"):  # a different force source
        make_policy("tiny_estimated&tiny_none")
    with pytest.raises(ValueError, match="--rtc"):
        make_policy("tiny_estimated&tiny_estimated", rtc=True)


def test_a_handover_rollout_is_the_operator_s_episode_until_the_stage_then_the_policy_s(tmp_path):
    # a sub-skill evaluation: up to the handover the robot is exactly where the demonstrator takes it
    from fwbc.data.stream import read_stream
    from fwbc.runtime.actors import HandoverActor
    from fwbc.runtime.episode import rollout, run_episode

    r = rollout("tiny_estimated", "wipe", 33003, tmp_path / "ho", handover_stage=2, max_seconds=8.0, latency_ms=70.0)
    assert r["handover_stage"] == 2 and r["stage"] >= 2
    pick_s = r["stage_times_s"][1]
    assert pick_s <= r["handover_s"] < pick_s + 0.1  # the next 15 Hz frame after the pick
    op = run_episode("wipe", 0, 33003, tmp_path / "op", cameras=False, compensation="off", max_seconds=8.0)
    ho, demo = read_stream(r["stream"]), read_stream(tmp_path / "op" / op.stream)
    k = int(round(r["handover_s"] * 200))
    np.testing.assert_array_equal(np.asarray(ho["arm_q_des"])[:k], np.asarray(demo["arm_q_des"])[:k])
    src = np.asarray(ho["action_source"])
    assert all(s.startswith("operator") for s in src[:k])
    assert all(s.startswith(("chunk", "hold")) for s in src[k:]) and any(s.startswith("chunk") for s in src[k:])
    with pytest.raises(ValueError, match="handover stage"):
        HandoverActor(None, None, 5)
    with pytest.raises(ValueError, match="stage count, an operator state"):
        HandoverActor(None, None, None)


def test_a_handover_at_an_operator_state_waits_for_the_operator_to_enter_it(tmp_path):
    # wiping's first stroke: the operator picks, drives to the board, presses and starts its raster;
    # the policy takes over from the next 15 Hz frame on, with the eraser on the board
    from fwbc.data.stream import read_stream
    from fwbc.runtime.actors import HandoverActor, OperatorActor
    from fwbc.runtime.episode import rollout, start_task

    r = rollout(
        "tiny_estimated",
        "wipe",
        33003,
        tmp_path / "ho",
        handover_stage=2,
        handover_state="wipe",
        max_seconds=20.0,
        latency_ms=70.0,
    )
    assert r["handover_state"] == "wipe" and r["handover_s"] is not None
    assert r["handover_s"] > r["stage_times_s"][1] + 2.0  # well after the pick: the drive and the press came first
    st = read_stream(r["stream"])
    k = int(round(r["handover_s"] * 200))
    assert all(s.startswith("operator") for s in np.asarray(st["action_source"])[:k])
    assert st["gt_wrench_ee"][k - 1, 0] < -5.0  # the eraser presses on the board at the handover
    task, op_cls, sim, wbc, _ = start_task("wipe", 1)
    with pytest.raises(ValueError, match="not one of the operator's"):
        HandoverActor(OperatorActor(op_cls(task, wbc), sim, wbc), None, 2, "wiping")


def test_arm_targets_from_the_chunk_pose_follow_the_ik_until_the_gripper_holds():
    from fwbc.cli import ARM_FROM_POSE_MODES as CLI_MODES
    from fwbc.control.action import executed_action
    from fwbc.runtime.actors import ARM_FROM_POSE_MODES

    assert CLI_MODES == ARM_FROM_POSE_MODES
    wbc = WBC()
    home = np.array([0.0, -1.1, 2.0, 0.0, -0.9, 0.0])
    # a reach: the arm targets move 0.6 rad from the measured joints over the chunk; the chunk's joint
    # dims are wrong on purpose (0), its E-pose dims are the FK of the reach
    reach = home + np.linspace(0.0, 1.0, 15)[:, None] * np.array([0.3, 0.6, -0.6, 0.2, -0.4, 0.3])
    chunk = np.stack([executed_action(q, 0.04, np.zeros(3), wbc) for q in reach]).astype(np.float64)
    chunk[:, 0:6] = 0.0
    spec = PolicySpec("pi05_force", None, (), 16, 16, 15, 15, 15, "none")

    def first_targets(mode, held):
        actor = PolicyActor(lambda obs: chunk, spec, WBC(), 0.04, latency_s=0.0, arm_from_pose=mode)
        actor.reset(np.zeros(N_ACTION))
        obs = PolicyObservation(0.0, 0, np.r_[home, np.zeros(10)].astype(np.float32), "", memory={"gripper_held": held})
        actor.tick(0, 0.0, None, obs)
        return actor.exec.active.actions

    for mode, held in (("until_held", 0.0), ("always", 1.0)):
        got = first_targets(mode, held)
        assert np.max(np.abs(got[:, 0:6] - reach)) < 1e-4  # the IK of the pose recovers the reach
        assert np.array_equal(got[:, 6:], chunk[:, 6:])  # gripper, base and pose untouched
    assert np.array_equal(first_targets("until_held", 1.0), chunk)  # holding: the joint targets drive
    assert np.array_equal(first_targets("never", 0.0), chunk)
    with pytest.raises(ValueError, match="arm_from_pose"):
        PolicyActor(lambda obs: chunk, spec, WBC(), 0.04, arm_from_pose="sometimes")
