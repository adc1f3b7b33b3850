"""Faults in the closed loop: the robot stays up, the base command stays finite, inside the
WBC limits and inside its acceleration limit, the compensation residual never moves faster than its
slew limit (so it decays and resumes without a jump), every tick is logged, and every fault and
reaction is in the log."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fwbc.compensation.shaper import ShaperConfig
from fwbc.control.wbc import WBCConfig
from fwbc.data.stream import read_stream
from fwbc.robot.interface import CONTROL_DT_S
from fwbc.runtime.actors import LocalPolicy
from fwbc.runtime.episode import rollout
from fwbc.runtime.faults import FAULTS, plan_faults

LIMITS = np.array([WBCConfig().vx_limit_mps, WBCConfig().vy_limit_mps, WBCConfig().wz_limit_rps])
SLEW = np.array(ShaperConfig().slew_per_s) * CONTROL_DT_S
BASE_STEP = np.array(WBCConfig().base_accel_limit) * CONTROL_DT_S
REACTION = {
    "torque_dropout": "estimator input invalid",
    "imu_freeze": "IMU frozen",
    "estimator_crash": "estimator raised",
    "policy_stall_200": "policy stalled 200 ms",
    "server_drop": "policy query failed",
    "reorder": "out-of-order sample",
}


@pytest.fixture(scope="module")
def policy():
    return LocalPolicy("tiny_estimated")


def check_envelope(res, st_):
    assert not res["fell"]
    n = int(round(res["sim_s"] * 200))
    assert len(st_["t_s"]) == n  # every tick logged
    u = st_["base_cmd_exec"]
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= LIMITS + 1e-12)
    assert np.all(np.abs(np.diff(u, axis=0)) <= BASE_STEP + 1e-12)  # the WBC's acceleration limit
    assert np.all(np.abs(np.diff(st_["comp_residual"], axis=0)) <= SLEW + 1e-12)


@pytest.mark.parametrize(
    "fault",
    [
        "torque_dropout",
        "torque_spike",
        "imu_freeze",
        "encoder_stuck",
        "estimator_crash",
        "policy_stall_200",
        "reorder",
        "server_drop",
    ],
)
def test_each_fault_keeps_the_envelope_and_is_logged(fault, policy, tmp_path):
    res = rollout(
        "tiny_estimated",
        "door",
        21,
        tmp_path,
        compensation="on",
        latency_ms=30,
        max_seconds=5.0,
        faults=fault,
        infer=policy,
    )
    st_ = read_stream(res["stream"])
    check_envelope(res, st_)
    f = res["faults"][0]
    ev = st_["event"]
    if not fault.startswith("policy_stall"):  # a stall is seen only as its reaction (the late chunk)
        assert any(f"fault {fault}" in e for e in ev), "the injected fault is not in the log"
    if fault in REACTION:
        assert any(REACTION[fault] in e for e in ev), f"no reaction {REACTION[fault]!r} logged"
    if fault in ("torque_dropout", "imu_freeze", "estimator_crash"):  # invalid estimate → residual at zero
        late = (st_["t_s"] >= f["t_start_s"] + 0.5) & (st_["t_s"] < f["t_end_s"])
        assert not st_["est_valid"][late].any() and np.all(st_["comp_residual"][late] == 0.0)
    if fault == "server_drop":  # the robot kept executing (held) and queries resumed after the window
        q_after = np.asarray(np.load(res["frames"])["chunk_t_obs_s"]) >= f["t_end_s"]
        assert q_after.any()


def test_unknown_fault_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown fault 'gremlin'"):
        plan_faults("gremlin", 0, 10.0)
    a, b = plan_faults("imu_freeze,reorder", 3, 10.0), plan_faults("imu_freeze,reorder", 3, 10.0)
    assert a == b and all(2.0 <= f.t_start_s <= 5.2 for f in a)


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(names=st.lists(st.sampled_from(FAULTS), min_size=1, max_size=4, unique=True), seed=st.integers(0, 10_000))
def test_any_fault_schedule_keeps_the_command_envelope(names, seed, policy, tmp_path_factory):
    out = tmp_path_factory.mktemp("sched")
    res = rollout(
        "tiny_estimated",
        "wipe",
        seed,
        out,
        compensation="on",
        latency_ms=30,
        max_seconds=4.0,
        faults=",".join(names),
        infer=policy,
    )
    check_envelope(res, read_stream(res["stream"]))


def test_rollout_records_the_checkpoint_step_through_a_fault_wrapper(tmp_path):
    """The rollout summary carries the policy's training step even when a fault wrapper stands in
    front of the policy (the step itself comes from the checkpoint: tests/policy/test_train.py)."""
    policy = LocalPolicy("tiny_estimated")
    policy.checkpoint_step = {"step": 7, "steps_planned": 9}  # a shipped checkpoint has none
    res = rollout(
        "tiny_estimated", "door", 21, tmp_path, latency_ms=30, max_seconds=0.5, faults="policy_stall_200", infer=policy
    )
    assert res["policy_step"] == {"step": 7, "steps_planned": 9}
    assert json.loads(next(tmp_path.glob("rollout_*.json")).read_text())["policy_step"] == {
        "step": 7,
        "steps_planned": 9,
    }
