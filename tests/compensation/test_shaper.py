"""Property tests of the base-command shaper: bounded, finite, rate-limited, zero after staleness."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fwbc.compensation.shaper import Shaper, ShaperConfig, inputs_valid, posture_within_envelope
from fwbc.robot.interface import CONTROL_DT_S

CFG = ShaperConfig()
wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-5, 5))
vec3 = st.lists(wild, min_size=3, max_size=3)


@st.composite
def sequences(draw):
    n = draw(st.integers(1, 120))
    steps = []
    t = 0.0
    for _ in range(n):
        t += draw(st.sampled_from([CONTROL_DT_S] * 6 + [0.0, 0.02, 0.3, -0.01]))
        steps.append(
            (
                draw(st.one_of(st.just(t), st.just(float("nan")))),
                draw(vec3),
                draw(vec3),
                draw(st.one_of(st.floats(0, 0.02), st.floats(allow_nan=True, allow_infinity=True))),
                draw(st.booleans()),
            )
        )
    return steps


@settings(max_examples=300, deadline=None)
@given(sequences())
def test_bounded_finite_rate_limited(seq):
    sh = Shaper(CFG)
    r_max, lim, slew = np.array(CFG.r_max), np.array(CFG.command_limits), np.array(CFG.slew_per_s)
    prev, t_last = np.zeros(3), None
    for t, r, u, age, ok in seq:
        # the shaper's Δt contract: the timestamp difference if it is in (0, 0.1] s, else one nominal tick
        gap = t - t_last if (t_last is not None and np.isfinite(t)) else np.nan
        dt = gap if 0 < gap <= 0.1 else CONTROL_DT_S
        t_last = t if np.isfinite(t) else t_last
        out = sh.step(t, r, u, age, ok)
        assert np.all(np.isfinite(out.u_exec)) and np.all(np.isfinite(out.residual))
        assert np.all(np.abs(out.residual) <= r_max + 1e-12)
        assert np.all(np.abs(out.u_exec) <= lim + 1e-12)
        assert np.all(np.abs(out.residual - prev) <= slew * dt + 1e-12)
        prev = out.residual


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3))
def test_staleness_ramps_to_zero_without_a_jump(r, u):
    sh = Shaper(CFG)
    for k in range(200):
        sh.step(k * CONTROL_DT_S, r, u, 0.0)
    before = sh.state.r.copy()
    ramp = int(np.max(np.array(CFG.r_max) / (np.array(CFG.slew_per_s) * CONTROL_DT_S))) + 1
    outs = [sh.step((200 + k) * CONTROL_DT_S, r, u, 1.0) for k in range(ramp)]  # stale estimate
    steps = np.diff(np.vstack([before] + [o.residual for o in outs]), axis=0)
    assert np.all(np.abs(steps) <= np.array(CFG.slew_per_s) * CONTROL_DT_S + 1e-12)
    assert np.all(outs[-1].residual == 0.0) and outs[-1].gated


def test_deadband_lowpass_and_headroom():
    sh = Shaper(CFG)
    for k in range(400):
        out = sh.step(k * CONTROL_DT_S, [0.004, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0)
    assert np.all(out.residual == 0.0)  # inside the deadband
    sh.reset()
    for k in range(400):
        out = sh.step(k * CONTROL_DT_S, [0.1, 0.0, 0.0], [0.98, 0.0, 0.0], 0.0)
    assert abs(out.u_exec[0] - 1.0) < 1e-9 and out.residual[0] <= 0.02 + 1e-9  # headroom to the 1 m/s limit
    sh.reset()
    first = sh.step(0.0, [0.1, 0, 0], [0, 0, 0], 0.0).residual[0]
    assert 0 < first < 0.1 * 0.2  # low-pass + slew: no step response


def test_input_validity_gate():
    assert inputs_valid(CFG, np.zeros(6), np.zeros(2), np.zeros(3))
    assert not inputs_valid(CFG, np.array([np.nan, 0, 0, 0, 0, 0]), np.zeros(2), np.zeros(3))
    assert not inputs_valid(CFG, np.array([1e4, 0, 0, 0, 0, 0]), np.zeros(2), np.zeros(3))
    assert not inputs_valid(CFG, np.zeros(6), np.array([1.0, 0.0]), np.zeros(3))


def test_posture_guard_yields_along_the_slew_limit_and_reopens():
    roll_max, pitch_max = CFG.posture_guard_rad
    assert posture_within_envelope(CFG, [roll_max, -pitch_max])
    assert not posture_within_envelope(CFG, [0.0, -1.01 * pitch_max])  # tipping back
    assert not posture_within_envelope(CFG, [1.01 * roll_max, 0.0])
    assert not posture_within_envelope(CFG, [np.nan, 0.0]) and not posture_within_envelope(CFG, [0.0])
    sh = Shaper(CFG)
    for k in range(200):
        sh.step(k * CONTROL_DT_S, [0.1, 0.0, 0.0], [0.05, 0.0, 0.0], 0.0)
    assert sh.state.r[0] > 0.09
    ramp = int(0.1 / (CFG.slew_per_s[0] * CONTROL_DT_S)) + 1
    outs = [sh.step((200 + k) * CONTROL_DT_S, [0.1, 0, 0], [0.05, 0, 0], 0.0, posture_ok=False) for k in range(ramp)]
    assert all(o.gated and o.reason == "posture outside the compensation's envelope" for o in outs)
    assert np.all(np.abs(np.diff([o.residual[0] for o in outs])) <= CFG.slew_per_s[0] * CONTROL_DT_S + 1e-12)
    assert outs[-1].residual[0] == 0.0 and outs[-1].u_exec[0] == 0.05  # the nominal command alone
    back = [sh.step((300 + k) * CONTROL_DT_S, [0.1, 0, 0], [0.05, 0, 0], 0.0) for k in range(200)]
    assert not back[-1].gated and back[-1].residual[0] > 0.09  # back inside: the residual returns
