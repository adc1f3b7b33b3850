"""Each task's five stage conditions turn on and off in a real operator episode, the latched stage
climbs 0 → 5 in order, and the task physics (latch, closer, dirt removal) behave as documented."""

import mujoco
import numpy as np
import pytest

from fwbc.runtime.actors import operator_actor
from fwbc.runtime.episode import start_task
from fwbc.runtime.loop import ControlLoop
from fwbc.runtime.tasks import make_task
from fwbc.sim.robot_sim import SimRobot


class StageRecorder:
    """Loop subscriber: the stage conditions and latched stage of every tick."""

    def on_episode_start(self, loop):
        self.conds, self.stages = [], []

    def on_tick(self, d):
        self.conds.append(d.conditions)
        self.stages.append(d.stage)

    def on_episode_end(self, loop, result):
        pass


def run_operator(name: str, seed: int = 3):
    task, op_cls, sim, wbc, s = start_task(name, seed)
    rec = StageRecorder()
    actor = operator_actor(op_cls(task, wbc), sim, wbc)
    loop = ControlLoop(sim, wbc, actor, world=sim, task=task, subscribers=[rec], compensation="support")
    loop.reset(s)
    loop.run(int(task.max_seconds * 200))
    return np.array(rec.conds), np.array(rec.stages), task, sim


@pytest.mark.parametrize("name", ["pick_place", "door", "wipe"])
def test_stages_turn_on_and_off_and_latch_in_order(name):
    conds, stages, task, _ = run_operator(name)
    assert stages[-1] == 5, f"{name}: operator reached only stage {stages[-1]}"
    assert np.all(np.diff(stages) >= 0)
    for k in range(5):
        assert conds[:, k].any() and (~conds[:, k]).any(), f"{name}: stage {task.stage_names[k]} never toggles"
        first = np.argmax(stages > k)
        assert conds[first, k]  # a stage completes on a tick where its condition holds
        if k > 0:
            assert stages[first - 1] == k  # ... and only after the previous one


def test_a_grasp_needs_the_object_between_the_pads(monkeypatch):
    from fwbc.sim.tasks import base

    task, _ = make_task("door", 0, 0)
    sim = SimRobot(world_xml=task.world_xml(), equality_xml=task.equality_xml())
    sim.reset(seed=0, base_xy_yaw=task.base_start())
    task.setup(sim)
    assert not base.grasped(sim, task.handle_geoms)  # the hand is nowhere near the handle
    monkeypatch.setattr(base, "touching", lambda sim, a, b: True)  # both pads on the bar
    sim.data.qpos[sim.grip_qadr] = 0.010  # the bar holds the fingers apart
    assert base.grasped(sim, task.handle_geoms)
    sim.data.qpos[sim.grip_qadr] = 0.0  # closed on air: both closed pads on the bar
    assert not base.grasped(sim, task.handle_geoms)


def test_door_latch_and_closer():
    task, _ = make_task("door", 0, 0)
    sim = SimRobot(world_xml=task.world_xml(), equality_xml=task.equality_xml())
    sim.reset(seed=0, base_xy_yaw=task.base_start())
    task.setup(sim)
    d = sim.data
    assert task.latched()
    d.qpos[task.lever_q] = task.latch_release_rad + 0.05
    task.step_physics(sim)
    assert not task.latched()
    d.qpos[task.lever_q] = 0.0
    d.qpos[task.hinge_q] = 0.5
    task.step_physics(sim)
    assert not task.latched()  # open door: the latch cannot engage
    mujoco.mj_forward(sim.model, d)
    radius = np.linalg.norm(task.handle_point_world(0.07)[:2] - task.hinge_xy)
    handle_force = -d.qfrc_passive[task.hinge_d] / radius
    assert 35.0 < handle_force < 60.0  # ≈ 50 N at the handle (closer stiffness ±15 % per episode)
    # the lever spring: releasing the latch takes ≈ 25 N at the grasp, more than the arm's servo
    # stiffness gives a hand that is only told where to go
    d.qpos[task.lever_q] = task.latch_release_rad
    mujoco.mj_forward(sim.model, d)
    lever_dof = sim.model.jnt_dofadr[sim.model.joint("handle_lever").id]
    assert 20.0 < -d.qfrc_passive[lever_dof] / 0.07 < 40.0  # the spring's force 7 cm out on the bar
    d.qpos[task.hinge_q] = 1.3
    mujoco.mj_forward(sim.model, d)
    assert not task.stage_conditions(sim)[3]  # open past 1.1 rad, but not by the hand: no Push
    d.qpos[task.lever_q] = 0.0
    d.qpos[task.hinge_q] = 0.0
    task.step_physics(sim)
    assert task.latched()  # closed with the handle up: re-latched
    d.qvel[task.hinge_d] = -0.5
    task.step_physics(sim)
    assert d.qfrc_applied[task.hinge_d] > 0  # back-check resists closing
    d.qvel[task.hinge_d] = 0.5
    task.step_physics(sim)
    assert d.qfrc_applied[task.hinge_d] == 0  # ... not opening


def test_wiping_needs_force_and_sliding():
    task, _ = make_task("wipe", 0, 0)
    sim = SimRobot(world_xml=task.world_xml())
    sim.reset(seed=0, base_xy_yaw=(-1.0, -1.0, 0.0))  # robot out of the way
    task.setup(sim)
    m, d = sim.model, sim.data
    qa = m.jnt_qposadr[m.joint("eraser_free").id]
    da = m.jnt_dofadr[m.joint("eraser_free").id]
    y, z = task.cell_centres()
    iy, iz = np.argwhere(task.dirt0 > 0)[0]
    hx = task.eraser_half_m[0]

    lean = task.lean_rad  # the eraser flat on the leaning face
    quat = [np.cos(lean / 2), 0, np.sin(lean / 2), 0]

    def press(force_n, vy, ticks=40):
        before = task.dirt.sum()
        centre = np.array([task.face_x(z[iz]), y[iy], z[iz]]) - (hx - 0.0005) * task.face_normal_world()
        d.qpos[qa : qa + 7] = [*centre, *quat]
        for _ in range(ticks):
            d.qvel[da : da + 6] = [0, vy, 0, 0, 0, 0]
            f = force_n * task.face_normal_world()
            d.xfrc_applied[task.eraser_body] = [f[0], 0, f[2] + m.body_mass[task.eraser_body] * 9.81, 0, 0, 0]
            mujoco.mj_step(m, d, nstep=5)
            task.step_physics(sim)
        return before - task.dirt.sum()

    assert press(20.0, 0.0) == 0.0  # pressing without sliding
    assert press(4.0, 0.1) == 0.0  # sliding below the force window
    assert press(20.0, 0.1) > 0.5  # both: dirt comes off
    assert 0 < task.cleaned_fraction() < 1
    assert press(60.0, 0.1, ticks=40) == 0.0 and not task.marked  # above the window: no cleaning, not yet marked
    press(60.0, 0.1, ticks=200)  # sustained excess (1 s): the board is marked for good
    assert task.marked and not task.stage_conditions(sim)[2]


def test_force_window_accounting():
    task, _ = make_task("wipe", 3, 0)
    dt = 1 / 200
    assert not task.force_window(task.min_normal_force_n - 1, dt)
    assert task.force_window(task.min_normal_force_n, dt) and task.force_window(task.max_normal_force_n, dt)
    for _ in range(int(task.excess_limit_s / dt) - 1):
        assert not task.force_window(task.max_normal_force_n + 5, dt)
    assert not task.marked
    task.force_window(20.0, dt)  # a dip back into the window resets the excess timer
    for _ in range(int(task.excess_limit_s / dt) - 1):
        task.force_window(task.max_normal_force_n + 5, dt)
    assert not task.marked
    task.force_window(task.max_normal_force_n + 5, dt)
    task.force_window(task.max_normal_force_n + 5, dt)
    assert task.marked


def test_the_press_time_is_split_into_below_in_and_above_the_window():
    task, _ = make_task("wipe", 3, 0)
    dt = 1 / 200
    for fn, ticks in ((0.5, 10), (task.min_normal_force_n - 2, 20), (20.0, 40), (task.max_normal_force_n + 5, 60)):
        for _ in range(ticks):
            task.force_window(fn, dt)
    m = task.metrics()
    assert m["touch_s"] == pytest.approx(120 * dt)  # a graze under 1 N is not a touch
    assert m["in_window_s"] == pytest.approx(40 * dt)
    assert m["above_window_s"] == pytest.approx(60 * dt)


def test_task_randomisation_ranges():
    leans, dists, ks = [], [], []
    for seed in range(40):
        w, _ = make_task("wipe", seed, 0)
        leans.append(w.lean_rad)
        dists.append(w.board_x - w.nominal_board_x_m)
        door, _ = make_task("door", seed, 0)
        ks.append(door.closer_k / door.closer_k_nm_per_rad)
    assert max(np.abs(leans)) <= np.radians(5) and np.ptp(leans) > np.radians(6)
    assert max(np.abs(dists)) <= 0.05 and np.ptp(dists) > 0.06
    assert 0.85 <= min(ks) and max(ks) <= 1.15 and np.ptp(ks) > 0.2


def test_stain_families_and_eval_ratio():
    from fwbc.sim.tasks.base import TaskParams
    from fwbc.sim.tasks.wipe import Wipe

    fams = [Wipe(TaskParams(seed=s, variant="eval")).stain_family for s in range(300)]
    assert 0.25 < fams.count("id") / len(fams) < 0.42  # 1:2 in evaluation
    with pytest.raises(ValueError, match="variant"):
        Wipe(TaskParams(seed=0, variant="bogus"))
