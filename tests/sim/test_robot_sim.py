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
