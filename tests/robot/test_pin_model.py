"""Pinocchio (parsed from the generated MJCF) agrees with MuJoCo on arm gravity and E's Jacobian."""

import mujoco
import numpy as np
import pytest

from fwbc.robot.description import ARM_JOINT_NAMES, EE_SITE, RobotFigures
from fwbc.robot.mjcf import build_mjcf
from fwbc.robot.pin_model import PinRobot


@pytest.fixture(scope="module")
def models():
    m = mujoco.MjModel.from_xml_string(build_mjcf(include_floor=False))
    return m, mujoco.MjData(m), PinRobot.build()


def random_qpos(m, rng):
    q = np.zeros(m.nq)
    q[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    for j in range(1, m.njnt):
        adr = m.jnt_qposadr[j]
        lo, hi = m.jnt_range[j]
        q[adr] = rng.uniform(lo, hi) if m.jnt_limited[j] else rng.uniform(-np.pi, np.pi)
    return q


@pytest.mark.parametrize("seed", range(10))
def test_arm_gravity_and_ee_jacobian_match_mujoco(models, seed):
    m, d, pr = models
    rng = np.random.default_rng(seed)
    d.qpos[:] = random_qpos(m, rng)
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    arm_dofs = np.array([m.joint(n).dofadr[0] for n in ARM_JOINT_NAMES])
    q_pin = pr.q_from_mujoco(d.qpos)

    g_mj = d.qfrc_bias[arm_dofs]  # zero velocity: bias = gravity
    g_pin = pr.gravity(q_pin)[pr.arm_v_idx]
    assert np.max(np.abs(g_mj - g_pin)) <= 1e-6 * np.max(np.abs(g_mj))

    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, m.site(EE_SITE).id)
    j_mj = np.vstack([jacp, jacr])
    j_pin = pr.ee_jacobian_world(q_pin)
    # arm columns compare directly; base linear columns differ by the free-joint convention
    scale = np.max(np.abs(j_mj[:, arm_dofs]))
    assert np.max(np.abs(j_mj[:, arm_dofs] - j_pin[:, pr.arm_v_idx])) <= 1e-6 * scale
    rot = d.xmat[m.body("base").id].reshape(3, 3)
    j_pin_mj = j_pin.copy()
    j_pin_mj[:, 0:3] = j_pin[:, 0:3] @ rot.T
    assert np.max(np.abs(j_mj - j_pin_mj)) <= 1e-6 * np.max(np.abs(j_mj))


def test_total_mass_matches_the_figures():
    m = mujoco.MjModel.from_xml_string(build_mjcf(include_floor=False))
    fig = RobotFigures()
    assert m.body_subtreemass[m.body("base").id] == pytest.approx(fig.total_mass_kg)
    assert fig.total_mass_kg == pytest.approx(34.5, abs=0.5)
    assert m.body_mass[m.body("base").id] == pytest.approx(15.9)
    arm = sum(fig.arm.link_mass_kg) + 2 * fig.arm.finger_mass_kg
    assert 4.0 <= arm <= 5.0
    assert m.opt.timestep == pytest.approx(1e-3)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
