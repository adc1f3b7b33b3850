import numpy as np
import pytest

from fwbc.sim.config import SimConfig
from fwbc.sim.robot_sim import SimRobot


def run(sim, ticks=100):
    s = sim.reset(seed=11)
    out = []
    for _ in range(ticks):
        sim.write(sim.hold_command())
        s = sim.step()
        out.append(s)
    return out


def test_same_seed_same_episode_and_different_seed_differs():
    a, b = run(SimRobot()), run(SimRobot())
    assert np.array_equal(a[-1].arm_tau_meas, b[-1].arm_tau_meas)
    sim = SimRobot()
    sim.reset(seed=12)
    damping_12 = sim.model.dof_damping.copy()
    sim.reset(seed=11)
    assert not np.allclose(damping_12, sim.model.dof_damping)


def test_measured_torque_is_a_noisy_current_reading_not_the_joint_torque():
    sim = SimRobot()
    samples = run(sim, 200)
    true_motor = sim.data.qfrc_actuator[sim.arm_dadr]
    meas = samples[-1].arm_tau_meas
    assert not np.allclose(meas, true_motor, atol=1e-3)
    # but it is the same signal up to a few percent plus an offset of ~0.1 N·m
    assert np.all(np.abs(meas - true_motor) < 0.1 * np.abs(true_motor) + 0.6)


def test_ideal_config_measures_the_motor_torque_exactly():
    sim = SimRobot(SimConfig.ideal())
    samples = run(sim, 50)
    assert np.allclose(samples[-1].arm_tau_meas, sim.data.qfrc_actuator[sim.arm_dadr])
    assert np.allclose(samples[-1].arm_q, sim.data.qpos[sim.arm_qadr])


def test_encoders_are_quantised():
    sim = SimRobot()
    s = run(sim, 5)[-1]
    lsb = 2 * np.pi / sim.cfg.sensors.encoder_counts_per_rev
    assert np.allclose(s.arm_q / lsb, np.round(s.arm_q / lsb), atol=1e-6)


def test_latency_delays_samples():
    cfg = SimConfig()
    sim = SimRobot(cfg.replace(sensors=cfg.sensors.__class__(latency_ticks=3)))
    samples = run(sim, 10)
    assert samples[-1].t_s == pytest.approx(sim.t_s - 3 / 200)


def test_torque_saturation_and_nan_command():
    sim = SimRobot(SimConfig.ideal())
    sim.reset(seed=0)
    cmd = sim.hold_command()
    cmd.arm_tau_ff = np.full(6, 500.0)
    sim.write(cmd)
    sim.step()
    assert np.all(np.abs(sim.data.qfrc_actuator[sim.arm_dadr]) <= np.array(sim.cfg.figures.arm.torque_limit_nm) + 1e-9)
    cmd.arm_q_des = np.full(6, np.nan)
    with pytest.raises(ValueError, match="non-finite"):
        sim.write(cmd)


def test_config_serialises_to_json():
    import json

    d = json.loads(SimConfig().to_json())
    assert d["control_hz"] == 200 and d["physics_dt_s"] == 0.001


def test_wheel_servo_gain_is_drawn_per_episode_within_its_range():
    sim = SimRobot()
    cfg = sim.cfg
    lo, hi = (cfg.gains.wheel_kv_nms_per_rad * x for x in cfg.randomisation.wheel_kv_scale)
    kv = []
    for seed in (0, 1, 2, 0):
        sim.reset(seed=seed)
        kv.append(sim.wheel_kv_nms_per_rad)
        assert lo <= kv[-1] <= hi
        np.testing.assert_array_equal(sim.model.actuator_biasprm[sim.act_vel_wheel, 2], -kv[-1])
    assert kv[0] == kv[3] and len(set(kv[:3])) == 3
    ideal = SimRobot(SimConfig.ideal())
    ideal.reset(seed=1)
    assert ideal.wheel_kv_nms_per_rad == cfg.gains.wheel_kv_nms_per_rad


# ---- the `hard` profile (docs/sim.md, "Profiles") -----------------------------------------------
def _move(sim, seed=3, ticks=300):
    s = sim.reset(seed=seed)
    cmd = sim.hold_command()
    out = [s]
    for k in range(ticks):
        cmd.arm_q_des = sim.arm_q0 + 0.3 * np.sin(2 * np.pi * 0.5 * k / 200)
        sim.write(cmd)
        out.append(sim.step())
    return out


def test_profiles_by_name():
    from fwbc.runtime.tasks import sim_config_with
    from fwbc.sim.config import sim_profile
    from fwbc.sim.tasks.base import Override

    assert sim_profile("default") == SimConfig()
    hard = sim_config_with((Override.parse("sim.profile=hard"),))
    assert hard.profile == "hard" and hard == SimConfig.hard()
    scaled = sim_config_with((Override.parse("sim.profile=hard"), Override.parse("sim.damping_scale=x2")))
    assert scaled.motor == hard.motor and scaled.randomisation.damping_scale == (1.4, 2.6)
    with pytest.raises(ValueError, match="unknown sim profile 'soft'; choose from default, hard"):
        sim_profile("soft")
    with pytest.raises(ValueError, match="contradicts"):
        sim_config_with((Override.parse("sim.profile=hard"),), SimConfig())


def test_hard_velocity_is_the_encoder_difference_and_samples_are_one_or_two_ticks_late():
    sim = SimRobot(SimConfig.hard())
    lags = set()
    for seed in range(6):
        out = _move(sim, seed, 60)
        lags.add(sim.latency_ticks)
        assert 1 <= sim.latency_ticks <= 2
        # a sample measured at t arrives `latency` ticks later, stamped with its measurement time
        assert out[-1].t_s == pytest.approx(sim.t_s - sim.latency_ticks / 200)
        for a, b in zip(out[10:-1], out[11:], strict=True):
            np.testing.assert_allclose(b.arm_dq, (b.arm_q - a.arm_q) * 200, atol=1e-9)
            np.testing.assert_allclose(b.leg_dq, (b.leg_q - a.leg_q) * 200, atol=1e-9)
    assert lags == {1, 2}


def test_hard_tau_cmd_is_computed_from_the_held_measured_sample():
    sim = SimRobot(SimConfig.hard())
    sim.reset(seed=4)
    cmd = sim.hold_command()
    held = None
    for k in range(80):
        cmd.arm_q_des = sim.arm_q0 + 0.2 * np.sin(k / 15)
        sim.write(cmd)
        if held is not None:
            expect = sim.arm_kp * (cmd.arm_q_des - held.arm_q) - sim.arm_kd * held.arm_dq
            np.testing.assert_allclose(sim._tau_cmd[:6], expect, atol=1e-12)
        held = sim.step()
    # and the true-state command differs from the logged one by more than the sensor noise
    d = sim.data
    true = sim.arm_kp * (cmd.arm_q_des - d.qpos[sim.arm_qadr]) - sim.arm_kd * d.qvel[sim.arm_dadr]
    assert np.abs(true - sim._tau_cmd[:6]).max() > 0.05


def test_hard_plant_differs_from_the_description_by_a_fixed_unit_error():
    nominal, hard = SimRobot(SimConfig()), SimRobot(SimConfig.hard())
    for seed in (1, 2):
        hard.reset(seed=seed)
        for i in range(1, 7):
            b = nominal.model.body(f"arm_link{i}").id
            shift = np.linalg.norm(hard.model.body_ipos[b] - nominal.model.body_ipos[b])
            reach = max(np.linalg.norm(nominal.model.body_ipos[b]), 0.02)
            assert 0.1 * reach - 1e-12 <= shift <= 0.3 * reach + 1e-12
        if seed == 1:
            first = hard.model.body_ipos.copy()
    np.testing.assert_array_equal(first, hard.model.body_ipos)  # the same robot unit every episode
    inertia = hard.model.body_inertia[hard.model.body("arm_link2").id]
    assert all(inertia[k] <= inertia[(k + 1) % 3] + inertia[(k + 2) % 3] + 1e-15 for k in range(3))


def test_hard_friction_breaks_away_grows_with_load_and_falls_while_warming():
    sim = SimRobot(SimConfig.hard())
    mc = sim.cfg.motor
    sim.reset(seed=5)
    fc = sim._arm_fc_ep.copy()
    np.testing.assert_allclose(
        sim.cfg.passive.arm_frictionloss_nm, 2 * np.array(SimConfig().passive.arm_frictionloss_nm)
    )
    np.testing.assert_allclose(fc, sim.cfg.passive.arm_frictionloss_nm, rtol=0.31)  # randomised ±30 % per episode
    sim.write(sim.hold_command())  # at rest: breakaway = ratio × Coulomb (+ the load share)
    load = np.asarray(mc.arm_load_friction_frac) * np.abs(sim.data.qfrc_actuator[sim.arm_dadr])
    np.testing.assert_allclose(sim.model.dof_frictionloss[sim.arm_dadr], fc * mc.arm_stribeck_ratio + load, rtol=1e-6)
    sim.t_s = 600.0  # long warm: the Coulomb part has fallen by this episode's drop
    sim.data.qvel[sim.arm_dadr] = 1.0  # fast: no Stribeck part
    sim.write(sim.hold_command())
    load = np.asarray(mc.arm_load_friction_frac) * np.abs(sim.data.qfrc_actuator[sim.arm_dadr])
    warm = fc * (1 - sim._fric_drop * (1 - np.exp(-600 / mc.thermal_tau_s)))
    np.testing.assert_allclose(sim.model.dof_frictionloss[sim.arm_dadr], warm + load, rtol=1e-6)
    assert 0.2 <= sim._fric_drop <= 0.4


def test_hard_measured_torque_still_matches_the_ground_truth_through_the_sensor():
    """The sensor model's own reference (motor torque + true external torque, no noise) follows the
    reading to within its noise in free motion — also with drifting offsets and plant errors."""
    sim = SimRobot(SimConfig.hard())
    _move(sim, 6, 300)
    reference = sim.oracle_tau_free_meas(np.zeros(6))
    latest = sim._delay[-1]  # measured this tick (the robot hands it out `latency` ticks later)
    noise_sd = 0.02 * np.abs(latest.arm_tau_meas) + 0.02
    assert np.all(np.abs(latest.arm_tau_meas - reference) < 5 * noise_sd)
