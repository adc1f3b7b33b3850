import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwbc.interaction.wrench import WrenchProjector, dls_wrench, transform_wrench
from fwbc.sim.config import SimConfig
from fwbc.sim.ground_truth import ee_wrench_to_xfrc
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD, SimRobot


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_transform_matches_pinocchio_se3_act(seed):
    rng = np.random.default_rng(seed)
    placement = pin.SE3.Random()
    w = rng.normal(size=6) * 10
    ours = transform_wrench(placement.rotation, placement.translation, w)
    theirs = placement.act(pin.Force(w[:3], w[3:])).vector
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-10)


def test_exact_away_from_singularities_and_bounded_near_them():
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(6, 6))
    w = rng.normal(size=6)
    est = dls_wrench(jac, jac.T @ w)
    assert not est.near_singular
    np.testing.assert_allclose(est.wrench, w, rtol=1e-9)
    sing = jac.copy()
    sing[5] = sing[4]  # rank 5: one wrench direction produces no torque
    est = dls_wrench(sing, sing.T @ w)
    assert est.near_singular and est.sigma_min < 1e-9 and np.all(np.isfinite(est.wrench))
    assert np.linalg.norm(est.wrench) < 10 * np.linalg.norm(w)
    with pytest.raises(ValueError):
        dls_wrench(jac, np.zeros(5))


@pytest.mark.parametrize("seed", range(5))
def test_sim_wrench_recovered_from_its_joint_torques(seed):
    """A wrench applied at E in MuJoCo → ground-truth joint torques → DLS → the same wrench."""
    rng = np.random.default_rng(seed)
    sim = SimRobot(SimConfig.ideal())
    arm_q = HOME_ARM_Q_RAD + rng.uniform(-0.4, 0.4, 6)
    sim.reset(seed=seed, arm_q=arm_q)
    d = sim.data
    w_world = np.concatenate([rng.uniform(-30, 30, 3), rng.uniform(-3, 3, 3)])
    d.xfrc_applied[sim.hand_body] = ee_wrench_to_xfrc(d, sim.hand_body, sim.ee_site, w_world)
    gt = sim.ground_truth()
    proj = WrenchProjector()
    w_ee, w_body, est = proj.step(d.qpos[sim.arm_qadr], gt.tau_ext_nm)
    assert not est.near_singular
    np.testing.assert_allclose(w_ee, gt.wrench_ee, rtol=0.01, atol=0.01 * np.abs(gt.wrench_ee).max())
    np.testing.assert_allclose(w_body, gt.wrench_body, rtol=0.01, atol=0.01 * np.abs(gt.wrench_body).max())


def test_placement_matches_forward_kinematics():
    proj = WrenchProjector()
    q = HOME_ARM_Q_RAD + 0.3
    _, rot, pos = proj.ee_jacobian_and_placement(q)
    other = WrenchProjector()  # its own Pinocchio data: nothing shared with `proj`
    full = pin.neutral(other.pr.model)
    full[other._q_arm] = q
    ref = other.pr.ee_placement(full)
    assert not np.allclose(rot, np.eye(3))
    np.testing.assert_allclose(rot, ref.rotation, atol=1e-12)
    np.testing.assert_allclose(pos, ref.translation, atol=1e-12)


def test_non_finite_input_is_flagged_not_a_number():
    w_ee, w_b, est = WrenchProjector().step(HOME_ARM_Q_RAD, np.array([np.nan, 0, 0, 0, 0, 0]))
    assert np.all(np.isnan(w_ee)) and np.all(np.isnan(w_b)) and est.near_singular


def test_batch_twin_equals_the_per_tick_projection():
    rng = np.random.default_rng(3)
    proj = WrenchProjector()
    q = rng.uniform(-1.0, 1.0, (20, 6))
    tau = rng.normal(0.0, 2.0, (20, 6))
    tau[5] = np.nan  # an invalid estimate gives a NaN row, not an error
    w_ee, w_b = proj.batch(q, tau)
    for i in (0, 7, 19):
        e, b, _ = proj.step(q[i], tau[i])
        np.testing.assert_array_equal(w_ee[i], e)
        np.testing.assert_array_equal(w_b[i], b)
    assert np.all(np.isnan(w_ee[5])) and np.all(np.isfinite(w_ee[6]))
    with pytest.raises(ValueError, match=r"\(T, 6\)"):
        proj.batch(q[:, :5], tau[:, :5])
