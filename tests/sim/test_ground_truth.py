"""Ground-truth external load on the arm: an applied wrench and a held payload are recovered."""

import mujoco
import numpy as np
import pytest

from fwbc.sim.config import SimConfig
from fwbc.sim.ground_truth import ee_wrench_to_xfrc
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD, SimRobot


def test_known_wrench_at_ee_is_recovered():
    sim = SimRobot(SimConfig.ideal())
    sim.reset(seed=3, arm_q=HOME_ARM_Q_RAD + np.array([0.3, 0.2, -0.3, 0.5, 0.4, -0.6]))
    m, d = sim.model, sim.data
    wrench_world = np.array([12.0, -7.0, 20.0, 1.5, -0.8, 0.6])
    d.xfrc_applied[sim.hand_body] = ee_wrench_to_xfrc(d, sim.hand_body, sim.ee_site, wrench_world)
    gt = sim.ground_truth()
    r_ee = d.site_xmat[sim.ee_site].reshape(3, 3)
    expected_ee = np.concatenate([r_ee.T @ wrench_world[:3], r_ee.T @ wrench_world[3:]])
    assert np.allclose(gt.wrench_ee, expected_ee, rtol=0.01, atol=0.01 * np.abs(expected_ee).max())
    # joint torques against MuJoCo's own force-to-joint mapping (mj_applyFT at the COM)
    qfrc = np.zeros(m.nv)
    x = d.xfrc_applied[sim.hand_body]
    mujoco.mj_applyFT(m, d, x[:3].copy(), x[3:].copy(), d.xipos[sim.hand_body].copy(), sim.hand_body, qfrc)
    ref = qfrc[sim.arm_dadr]
    assert np.allclose(gt.tau_ext_nm, ref, atol=0.01 * np.abs(ref).max())
    # body frame: same force, moment about the base origin
    r_b = d.xmat[1].reshape(3, 3)
    lever = d.site_xpos[sim.ee_site] - d.xpos[1]
    m_b = r_b.T @ (wrench_world[3:] + np.cross(lever, wrench_world[:3]))
    assert np.allclose(gt.wrench_body, np.concatenate([r_b.T @ wrench_world[:3], m_b]), atol=1e-6 * 30)
    assert gt.contact


def test_no_load_reads_zero():
    sim = SimRobot(SimConfig.ideal())
    sim.reset(seed=0)
    gt = sim.ground_truth()
    assert not gt.contact
    assert np.all(gt.tau_ext_nm == 0) and np.all(gt.wrench_ee == 0)


@pytest.mark.parametrize("mass_kg", [0.36, 0.72])
def test_held_payload_reads_its_weight(mass_kg, tmp_path):
    from fwbc.data.stream import read_stream
    from fwbc.runtime.record import record

    # 6 s payload recording through the runtime: the arm holds still for the first half
    res = record("payload", 6.0, 1, tmp_path, payload_kg=mass_kg, config=SimConfig.ideal(), progress=False)
    st = read_stream(res.stream_path)
    hold = slice(400, 600)  # settled, still static
    fz = []
    for f_b, q in zip(st["gt_wrench_body"][hold, :3], st["gt_base_quat_wxyz"][hold], strict=True):
        r_wb = np.zeros(9)
        mujoco.mju_quat2Mat(r_wb, q)
        fz.append((r_wb.reshape(3, 3) @ f_b)[2])
    weight = mass_kg * 9.81
    assert np.mean(fz) == pytest.approx(-weight, rel=0.02)
    assert st["gt_contact"][hold].all()
