"""The WBC keeps the robot up, tracks base commands, and is compliant under a sustained push."""

import numpy as np
import pytest

from fwbc.control.wbc import WBC, WBCCommand, roll_pitch_from_quat_wxyz
from fwbc.runtime.episode import drive
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD, SimRobot


def simulate(seconds, command_at, seed=0, push_at=None, wbc_config=None):
    return drive(seconds, command_at, seed=seed, push_at=push_at, wbc_config=wbc_config)


def hold(u=(0.0, 0.0, 0.0)):
    return lambda t: WBCCommand(base_vel_cmd=np.array(u, float), arm_q_target=HOME_ARM_Q_RAD)


def test_stands_still_for_10_s():
    pos, quat, _ = simulate(10.0, hold())
    z = pos[:, 2]
    assert abs(z[-1] - z[200]) < 0.01  # height drift after the first second
    assert z.min() > 0.4
    assert np.linalg.norm(pos[-1, :2] - pos[0, :2]) < 0.05
    tilt = [max(map(abs, roll_pitch_from_quat_wxyz(q))) for q in quat]
    assert max(tilt) < np.radians(3)


def test_tracks_vx():
    pos, quat, vel = simulate(4.0, hold((0.5, 0, 0)))
    v_fwd = vel[200:, 0]  # after 1 s of acceleration; heading stays ~0
    assert np.mean(v_fwd) == pytest.approx(0.5, rel=0.10)


def test_tracks_yaw_rate():
    _, _, vel = simulate(4.0, hold((0, 0, 0.5)))
    assert np.mean(vel[200:, 5]) == pytest.approx(0.5, rel=0.20)


def test_tracks_vy_with_the_steering_joints():
    _, _, vel = simulate(4.0, hold((0, 0.3, 0)))
    assert np.mean(vel[300:, 1]) == pytest.approx(0.3, rel=0.2)


def test_50_n_push_drifts_and_tilts_without_falling():
    pos, quat, _ = simulate(4.0, hold(), push_at=lambda t: [50.0 if 1.0 <= t < 3.0 else 0.0, 0, 0])
    drift = np.linalg.norm(pos[599, :2] - pos[199, :2])
    pitch = np.array([roll_pitch_from_quat_wxyz(q)[1] for q in quat])
    tilt = np.max(np.abs(pitch[200:600] - pitch[199]))
    assert drift > 0.01
    assert tilt > np.radians(0.2)
    assert pos[:, 2].min() > 0.4  # did not fall


def test_nan_command_is_rejected():
    sim, wbc = SimRobot(), WBC()
    s = sim.reset(seed=0)
    with pytest.raises(ValueError, match="base_vel_cmd"):
        wbc.step(s, WBCCommand(base_vel_cmd=np.array([np.nan, 0, 0])))


def test_base_command_is_clipped_to_limits():
    wbc = WBC()
    assert np.allclose(wbc.clip_base_command([5.0, -5.0, 9.0]), wbc.base_limits * [1, -1, 1])


def test_base_command_steps_are_ramped_at_the_acceleration_limit():
    sim, wbc = SimRobot(), WBC()
    s = sim.reset(seed=0)
    step = np.array(wbc.cfg.base_accel_limit) * 0.005
    target = np.array([5.0, -5.0, 9.0])  # a jump far past the limits
    execs = []
    for _ in range(60):
        wbc.step(s, WBCCommand(base_vel_cmd=target.copy(), arm_q_target=HOME_ARM_Q_RAD))
        execs.append(wbc.last_exec.copy())
    execs = np.array(execs)
    np.testing.assert_allclose(execs[0], step * [1, -1, 1])  # the first tick moves one step from rest
    assert np.all(np.abs(np.diff(execs, axis=0)) <= step + 1e-12)
    np.testing.assert_allclose(execs[-1], wbc.base_limits * [1, -1, 1])  # then it sits at the limits
    wbc.step(s, WBCCommand(base_vel_cmd=np.zeros(3), arm_q_target=HOME_ARM_Q_RAD))
    np.testing.assert_allclose(wbc.last_exec, wbc.base_limits * [1, -1, 1] - step * [1, -1, 1])  # a stop ramps too
    wbc.reset()
    np.testing.assert_array_equal(wbc.last_exec, np.zeros(3))


def test_ik_reaches_a_pose():
    wbc = WBC()
    target = wbc.ee_pose_body(HOME_ARM_Q_RAD + 0.2)
    q = HOME_ARM_Q_RAD.copy()
    quat = np.roll(__import__("pinocchio").Quaternion(target.rotation).coeffs(), 1)  # xyzw -> wxyz
    for _ in range(10):
        q = wbc.solve_arm_ik(q, target.translation, quat)
    assert np.linalg.norm(wbc.ee_pose_body(q).translation - target.translation) < 1e-3


def test_odometry_twist_measures_the_driven_body_velocity():
    from fwbc.runtime.actors import ScriptedActor
    from fwbc.runtime.loop import ControlLoop

    sim, wbc = SimRobot(), WBC()
    s = sim.reset(seed=0)
    seen = []

    class Odo:
        def on_episode_start(self, loop):
            pass

        def on_tick(self, d):
            seen.append((wbc.odometry_twist(d.sample), d.gt.base_lin_vel_w_mps[:2].copy()))

        def on_episode_end(self, loop, res):
            pass

    actor = ScriptedActor(hold((0.3, 0.1, 0.0)))
    loop = ControlLoop(sim, wbc, actor, world=sim, subscribers=[Odo()])
    loop.reset(s)
    loop.run(600)
    odo = np.array([o for o, _ in seen[300:]])
    true = np.array([v for _, v in seen[300:]])
    np.testing.assert_allclose(odo[:, :2].mean(axis=0), true.mean(axis=0), atol=0.02)
    assert odo[:, 0].mean() == pytest.approx(0.3, rel=0.15)


def test_odometry_hold_removes_the_speed_deficit_under_a_sustained_load():
    from fwbc.control.wbc import WBCConfig

    # drive at 0.2 m/s against a 60 N pull at the hand: the proportional wheel servos lose speed
    push = lambda t: [-60.0 if t >= 1.0 else 0.0, 0, 0]  # noqa: E731
    plain, _, _ = simulate(5.0, hold((0.2, 0, 0)), push_at=push)
    held, _, _ = simulate(5.0, hold((0.2, 0, 0)), push_at=push, wbc_config=WBCConfig(odometry_hold_ki_per_s=4.0))
    lag_plain = 0.2 * 3.0 - (plain[-1, 0] - plain[399, 0])
    lag_held = 0.2 * 3.0 - (held[-1, 0] - held[399, 0])
    assert lag_plain > 0.03  # the load costs several cm over 3 s without the hold
    assert lag_held < 0.5 * lag_plain


def test_ee_positions_body_is_the_forward_kinematics_of_every_joint_vector():
    wbc = WBC()
    q = np.stack([HOME_ARM_Q_RAD + d for d in (0.0, 0.2, -0.3, 0.4)]).reshape(2, 2, 6)
    p = wbc.ee_positions_body(q)
    assert p.shape == (2, 2, 3)
    for idx in np.ndindex(2, 2):
        np.testing.assert_allclose(p[idx], wbc.ee_pose_body(q[idx]).translation)
    assert not np.allclose(p[0, 0], p[0, 1])  # different joints, different hands


def test_ee_positions_world_place_the_body_frame_hand_by_the_base_pose():
    import pinocchio as pin

    wbc = WBC()
    q = np.stack([HOME_ARM_Q_RAD, HOME_ARM_Q_RAD + 0.3])
    base = np.array([[0.5, -0.2, 0.45], [1.0, 0.3, 0.5]])
    yaw = np.array([0.0, np.pi / 2])
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)  # wxyz about z
    e = wbc.ee_positions_world(q, base, quat)
    for i in range(2):
        world_from_b = pin.SE3(pin.Quaternion(*quat[i]).toRotationMatrix(), base[i])  # (w, x, y, z)
        np.testing.assert_allclose(e[i], (world_from_b * wbc.ee_pose_body(q[i])).translation, atol=1e-12)
    e_b = wbc.ee_pose_body(q[1]).translation  # a quarter turn: B's x is the world's y
    np.testing.assert_allclose(e[1], base[1] + [-e_b[1], e_b[0], e_b[2]], atol=1e-12)
