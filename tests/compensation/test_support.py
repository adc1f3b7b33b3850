"""The demonstrator's body support: the textbook wheel-servo deficit of the true load, with this
episode's gain, plus an integral of the true speed deficit (the wheels' creep), only while the base
is driven under load; no yaw term; bounded; gone when the load is."""

import numpy as np

from fwbc.compensation.support import BodySupport
from fwbc.control.wbc import WBC
from fwbc.sim.ground_truth import GroundTruth
from fwbc.sim.robot_sim import SimRobot


def _gt(f_body, contact=True, vel_b=(0.0, 0.0)):
    z = np.zeros(6)
    return GroundTruth(
        tau_ext_nm=np.zeros(6),
        wrench_ee=z,
        wrench_body=np.concatenate([f_body, [0.0, 0.0, 0.0]]),
        base_pos_m=np.zeros(3),
        base_quat_wxyz=np.array([1.0, 0, 0, 0]),
        base_vel_lin_w_ang_b=np.array([vel_b[0], vel_b[1], 0.0, 0.0, 0.0, 0.0]),
        contact=contact,
    )


def test_support_is_the_wheel_servo_deficit_of_the_load_with_this_episodes_gain():
    sim, wbc = SimRobot(), WBC()
    sim.reset(seed=4)
    sup = BodySupport(sim, wbc)
    c = wbc.fig.legs.wheel_radius_m**2 / (4 * sim.wheel_kv_nms_per_rad)
    u = np.array([0.2, 0.0, 0.3])
    r = sup.residual(u, _gt(np.array([-40.0, 10.0, 0.0]), vel_b=(0.2, 0.0)))  # the body keeps up: no creep
    np.testing.assert_allclose(r, [40.0 * c, -10.0 * c, 0.0])  # no yaw term: the WBC's gyro PI holds the yaw rate
    for _ in range(200):  # 1 s with the body 0.05 m/s slow: the creep term integrates the deficit
        r = sup.residual(u, _gt(np.array([-40.0, 10.0, 0.0]), vel_b=(0.15, 0.0)))
    np.testing.assert_allclose(r[0], 40.0 * c + BodySupport.creep_ki_per_s * 0.05 * 1.0, rtol=1e-6)
    sup.reset()
    big = sup.residual(np.array([0.2, 0.0, 0.0]), _gt(np.array([-4000.0, 0.0, 0.0])))
    assert big[0] == BodySupport.limit[0]  # bounded
    sup.reset()
    assert not np.any(sup.residual(np.zeros(3), _gt(np.array([-40.0, 0, 0]))))  # base commanded still
    assert not np.any(sup.residual(np.array([0.2, 0, 0]), _gt(np.array([-3.0, 0, 0]))))  # no real load
    sup.residual(np.array([0.2, 0, 0]), _gt(np.array([-40.0, 0, 0])))
    for _ in range(400):
        r = sup.residual(np.array([0.2, 0, 0]), _gt(np.zeros(3), contact=False))
    assert np.abs(r).max() < 1e-4  # decays once the load is gone


def test_gain_follows_the_episode_wheel_servo():
    sim, wbc = SimRobot(), WBC()
    gains = set()
    for seed in range(3):
        sim.reset(seed=seed)
        gains.add(round(BodySupport(sim, wbc).gain_m_per_s_per_n, 9))
    assert len(gains) == 3
