"""The scripted operator acts through the policy's action interface: its force intent is a
virtual-target offset the joint servos turn into that force, and its recorded 15 Hz actions,
replayed on the same seed, reproduce the episode."""

import numpy as np
import pytest

from fwbc.data.collect import append_manifest
from fwbc.runtime.episode import replay_episode, run_episode, start_task


def test_force_intent_is_a_virtual_target_the_servo_stiffness_turns_into_that_force():
    task, op_cls, sim, wbc, s = start_task("wipe", 1)
    f_b = np.array([18.0, 2.0, -3.0])
    with_force, without = op_cls(task, wbc), op_cls(task, wbc, force=False)
    target = np.array([0.45, 0.0, 0.2])
    a_f = with_force.output(sim, s, np.zeros(3), ee_pos_b=target, force_b=f_b)
    a_0 = without.output(sim, s, np.zeros(3), ee_pos_b=target, force_b=f_b)
    q_contact = a_0.action[:6].astype(float)
    np.testing.assert_allclose(with_force._last_q, q_contact, atol=1e-6)  # same pose target, same IK
    kp = np.asarray(sim.cfg.gains.arm_kp_nm_per_rad)
    # at the contact pose the servo torque Kp (q_target − q_contact) is exactly Jᵀ f
    np.testing.assert_allclose(kp * (a_f.action[:6] - q_contact), wbc.ee_force_to_torque(q_contact, f_b), atol=2e-3)
    np.testing.assert_array_equal(a_f.force_intent_b, f_b)
    np.testing.assert_array_equal(a_0.force_intent_b, np.zeros(3))  # nothing is pressed without the intent


@pytest.mark.parametrize("task", ["door", "wipe"])
def test_replaying_recorded_actions_reproduces_the_stage_timeline(task, tmp_path):
    seed = {"door": 20000, "wipe": 20001}[task]
    rec = run_episode(task, 0, seed, tmp_path / "data", cameras=False)
    append_manifest(tmp_path / "data", rec)
    assert rec.stage >= 3, f"{task}: the operator reached only stage {rec.stage}"
    res = replay_episode(tmp_path / "data", 0, tmp_path / "replay")
    assert res["same_stage_timeline"], res
    assert res["replayed_stage_times_s"] == rec.stage_times_s and len(rec.stage_times_s) == rec.stage
    from fwbc.data.stream import read_stream

    a, b = read_stream(tmp_path / "data" / rec.stream), read_stream(res["stream"])
    np.testing.assert_array_equal(a["arm_q"], b["arm_q"])  # the sim is deterministic: bit for bit
    np.testing.assert_array_equal(a["base_cmd_exec"], b["base_cmd_exec"])


def test_replay_refuses_a_missing_episode(tmp_path):
    rec = run_episode("touch", 0, 3, tmp_path / "data", cameras=False)
    append_manifest(tmp_path / "data", rec)
    with pytest.raises(ValueError, match="no finished episode 7"):
        replay_episode(tmp_path / "data", 7, tmp_path / "replay")


def test_the_door_push_keeps_the_elbow_bent_so_the_load_is_seen_in_the_joint_torques(tmp_path):
    # a straight arm is a singularity: a push along it makes no joint torque, so HSR-Force (and any
    # compensation fed by it) could not see the closer's load, and the force intent would do nothing
    from fwbc.data.stream import read_stream
    from fwbc.interaction.wrench import WrenchProjector

    rec = run_episode("door", 0, 20000, tmp_path, cameras=False)
    assert rec.stage == 5
    st = read_stream(tmp_path / rec.stream)
    push = np.flatnonzero(st["phase"] == "contact-hold")
    assert len(push) > 400  # > 2 s of pushing
    assert st["arm_q"][push, 2].min() > 0.3  # elbow (rad; 0 = straight)
    proj = WrenchProjector()
    fx = np.array([proj.step(st["arm_q"][i], st["gt_tau_ext"][i])[1][0] for i in push[::20]])
    fx_true = st["gt_wrench_body"][push[::20], 0]
    assert fx_true.mean() < -25.0  # the closer pushes the body back (N, in B)
    np.testing.assert_allclose(fx, fx_true, atol=3.0)


def test_the_wiping_pregrasp_ends_when_the_hand_has_settled_not_on_a_timer(tmp_path):
    from fwbc.data.stream import read_stream

    rec = run_episode("wipe", 0, 20001, tmp_path, cameras=False)
    assert rec.stage >= 2
    st = read_stream(tmp_path / rec.stream)
    dq = np.abs(st["arm_dq"]).max(axis=1)
    v = np.hypot(*st["gt_base_vel"][:, :2].T)
    before_pick = np.flatnonzero(st["stage"] < 2)
    still_s = float(np.sum((dq[before_pick] < 0.05) & (v[before_pick] < 0.02))) / 200
    # with the operator's former timed 1.5 s hold this seed had 1.455 s of a motionless robot before the
    # pick; what is left (0.965 s) is the gripper closing on the eraser (a visible change) and the first ticks
    assert still_s < 1.1, still_s


def test_the_wiping_operator_follows_the_eraser_not_its_clock(monkeypatch):
    # DAgger: the policy drives, so the operator's phase must follow what happened to the eraser
    import fwbc.teleop.wipe as wipe_op

    task, op_cls, sim, wbc, s = start_task("wipe", 1)
    op = op_cls(task, wbc)
    op.goto("to_board", 0.0)  # thinks it carries the eraser, which still rests on the table
    for k in range(5):
        op.act(k / 15, s, sim)
    assert op.state == "approach"  # 1/3 s without the eraser in the pads: pick it (again)
    monkeypatch.setattr(wipe_op, "grasped", lambda sim, geoms: True)  # the policy grasped it meanwhile
    for k in range(3):
        op.act(1 + k / 15, s, sim)
    assert op.state == "close"  # goes on from the grasp instead of labelling an open gripper


def test_the_wiping_labeller_starts_the_pick_where_a_policy_stops_and_restarts_when_it_drives_off():
    # a policy that stops 4.5 cm short of the standoff never meets the operator's own stop (2.5 cm):
    # as a DAgger labeller the operator starts its pick there, and re-approaches once the base is gone
    task, op_cls, sim, wbc, s = start_task("wipe", 1)
    ex, ey = task.eraser_xy0
    own, labeller = op_cls(task, wbc), op_cls(task, wbc)
    labeller.labelling = True
    s = sim.reset(seed=1, base_xy_yaw=(ex - own.standoff_m - 0.045, ey, 0.0))
    task.setup(sim)
    for op in (own, labeller):
        op.act(0.0, s, sim)
    assert (own.state, labeller.state) == ("approach", "pregrasp")
    for op in (own, labeller):  # the hand still home, 2 s into the slide onto the eraser
        op.goto("reach", 0.0)
        op.act(2.0, s, sim)
    assert (own.state, labeller.state) == ("close", "reach")  # the labeller does not close around air
    s = sim.reset(seed=1, base_xy_yaw=(ex - own.standoff_m - 0.15, ey, 0.0))
    task.setup(sim)
    labeller.act(0.1, s, sim)
    assert labeller.state == "approach"


def test_the_wiping_pick_scatter_moves_only_where_the_operator_stops():
    plain, op_cls, _, wbc, _ = start_task("wipe", 5)
    scattered, _, _, _, _ = start_task("wipe", 5, task_params=("pick_scatter_m=0.06",))
    world = {k: v for k, v in plain.values.items() if k != "pick_scatter_m"}
    assert world == {k: v for k, v in scattered.values.items() if k != "pick_scatter_m"}  # the world's draws
    assert not np.any(op_cls(plain, wbc).pick_offset_m)
    offset = op_cls(scattered, wbc).pick_offset_m
    assert 0 < np.abs(offset).max() <= 0.06


def test_the_wiping_press_scatter_moves_only_where_the_operator_stops_before_the_board():
    plain, op_cls, _, wbc, _ = start_task("wipe", 5)
    scattered, _, _, _, _ = start_task("wipe", 5, task_params=("press_scatter_m=0.07",))
    world = {k: v for k, v in plain.values.items() if k != "press_scatter_m"}
    assert world == {k: v for k, v in scattered.values.items() if k != "press_scatter_m"}
    plain_op, scattered_op = op_cls(plain, wbc), op_cls(scattered, wbc)
    assert plain_op.press_offset_x_m == 0.0 and not np.any(scattered_op.pick_offset_m)  # the pick stays put
    assert 0 < abs(scattered_op.press_offset_x_m) <= 0.07


def test_with_press_at_centre_the_wiping_base_stops_before_the_board_centre_and_the_arm_reaches_the_stain(tmp_path):
    # seed 6's one stain region is centred 10 cm to the right of the board's centre (world y −0.1)
    for centre in (False, True):
        params = ("press_at_centre=1",) if centre else ()
        task, op_cls, sim, wbc, s = start_task("wipe", 6, task_params=params)
        assert task.press_at_centre == float(centre)
        y0, y1, z0, z1 = task.stain_boxes()[0]
        assert (y0 + y1) / 2 < -0.05
        op = op_cls(task, wbc)
        inset = task.eraser_half_m[0] - op.grasp_offset_m
        stop_x = task.nominal_board_x_m - inset - op.board_reach_m  # its stop before the board
        s = sim.reset(seed=6, base_xy_yaw=(stop_x, 0.0, 0.0))  # standing before the board's centre
        task.setup(sim)
        op.goto("to_board", 0.0)
        a = op.act(0.1, s, sim)
        if centre:  # presses from here, the base still, the hand into the region's raster
            assert op.state == "press" and not np.any(a.action[7:10]) and y0 < op.path[0][0] < y1
        else:  # drives on sideways to the region's centre
            assert op.state == "to_board" and a.action[8] < -0.01  # base_vy_nom towards world −y
    # the whole episode: Wiping reached with the base in front of the centre whenever the eraser touches
    from fwbc.data.stream import read_stream

    rec = run_episode("wipe", 0, 6, tmp_path, cameras=False, task_params=("press_at_centre=1",))
    assert rec.stage >= 3, rec.stage_times_s
    st = read_stream(tmp_path / rec.stream)
    # pressing on the board: the hand's external force points back at the robot (world −x)
    wiping = (st["stage"] == 2) & (st["gt_wrench_ee"][:, 0] < -5.0)
    assert wiping.sum() > 200  # ≥ 1 s of it
    assert np.abs(st["gt_base_pos"][wiping, 1]).max() < 0.03


def test_with_carry_at_centre_the_wiping_hand_rides_at_the_board_mid_height_and_still_wipes(tmp_path):
    from fwbc.control.wbc import WBC
    from fwbc.data.stream import read_stream

    # seed 10's one stain region is centred 8.5 cm below the board's mid height: the default carry rides there
    params = ("press_at_centre=1", "carry_at_centre=1")
    task, *_ = start_task("wipe", 10, task_params=params)
    (_, _, z0, z1), mid = task.stain_boxes()[0], task.board_mid_z_m
    assert task.carry_at_centre == 1.0 and abs((z0 + z1) / 2 - mid) > 0.06
    rec = run_episode("wipe", 0, 10, tmp_path, cameras=False, task_params=params)
    assert rec.stage >= 3, rec.stage_times_s  # the arm moves to the stain at the board and wipes it
    st = read_stream(tmp_path / rec.stream)
    wbc = WBC()
    # on the way to the board (after the pick, the base past 0.4 m and moving, nothing touched yet)
    speed = np.linalg.norm(st["gt_base_vel"][:, :2], axis=1)
    touched = np.cumsum(st["gt_wrench_ee"][:, 0] < -5.0) > 0
    way = np.flatnonzero((st["stage"] == 2) & (st["gt_base_pos"][:, 0] > 0.4) & (speed > 0.1) & ~touched)
    assert len(way) > 100
    z = wbc.ee_positions_world(st["arm_q"][way], st["gt_base_pos"][way], st["gt_base_quat_wxyz"][way])[:, 2]
    assert abs(np.median(z) - mid) < 0.02, (np.median(z), mid)


def test_with_reach_on_arrival_the_wiping_hand_leaves_the_carry_pose_before_the_base_stops(tmp_path):
    from fwbc.control.wbc import WBC
    from fwbc.data.stream import read_stream
    from fwbc.teleop.wipe import WipeOperator

    params = ("reach_on_arrival=1",)
    rec = run_episode("wipe", 0, 10, tmp_path, cameras=False, task_params=params)
    assert rec.stage >= 3, rec.stage_times_s  # it still presses and wipes
    st = read_stream(tmp_path / rec.stream)
    wbc = WBC()
    touch = int(np.flatnonzero((st["stage"] >= 2) & (st["gt_wrench_ee"][:, 0] < -5.0))[0])
    stop_xy = st["gt_base_pos"][touch, :2]
    driving = np.abs(st["base_cmd_nom"][:, 0]) > 0.01  # the operator still commands the base forward
    to_stop = np.linalg.norm(st["gt_base_pos"][:, :2] - stop_xy, axis=1)
    # its last 6 cm to the stop before the first touch, the base still commanded (before the press state)
    last_cm = np.flatnonzero((np.arange(len(driving)) < touch) & (st["stage"] == 2) & driving & (to_stop < 0.06))
    assert len(last_cm) > 20
    hand_x_b = np.array([wbc.ee_pose_body(q).translation[0] for q in st["arm_q"][last_cm]])
    carry_x_b = WipeOperator.board_reach_m - 0.08  # the carry pose's hand ahead of the base
    assert hand_x_b.max() > carry_x_b + 0.015, (hand_x_b.max(), carry_x_b)


def test_with_min_passes_the_wiping_operator_wipes_a_clean_board_again_before_it_puts_the_eraser_back():
    for passes, then in ((1, "to_table"), (2, "to_board")):
        task, op_cls, sim, wbc, s = start_task("wipe", 6, task_params=(f"min_passes={passes}",))
        assert task.min_passes == passes
        op = op_cls(task, wbc)
        task.dirt[:] = 0.0  # the board is clean after the first pass
        op.box_i = len(task.stain_boxes()) - 1  # lifting off the last region
        op.goto("lift_off", 0.0)
        op.act(1.0, s, sim)
        assert op.state == then and op.passes == 1
    with pytest.raises(ValueError, match="min_passes"):
        start_task("wipe", 6, task_params=("min_passes=4",))


def test_the_door_labeller_grasps_where_a_policy_stops_and_follows_the_handle(monkeypatch):
    # the door operator's own approach ends within 1.5 cm below 3 cm/s, which a policy never met: its
    # DAgger labels were "arm home, gripper open" everywhere. As a labeller it starts the grasp 4.5 cm
    # short, closes only on the measured hand, goes on from the policy's grasp, restarts when lost
    import fwbc.teleop.door as door_op

    task, op_cls, sim, wbc, s = start_task("door", 1)
    g = task.handle_point_world(op_cls.grasp_along_bar_m, 0.0, 0.0)
    own, labeller = op_cls(task, wbc), op_cls(task, wbc)
    labeller.labelling = True
    s = sim.reset(seed=1, base_xy_yaw=(g[0] - own.standoff_m - 0.045, g[1], 0.0))
    task.setup(sim)
    for op in (own, labeller):
        op.act(0.0, s, sim)
    assert (own.state, labeller.state) == ("approach", "pregrasp")
    for op in (own, labeller):  # the hand still home, 2 s into the reach
        op.goto("reach", 0.0)
        op.act(2.0, s, sim)
    assert (own.state, labeller.state) == ("close", "reach")  # the labeller does not close around air
    monkeypatch.setattr(door_op, "grasped", lambda sim, geoms: True)  # the policy grasped the handle
    for k in range(3):
        labeller.act(3 + k / 15, s, sim)
    assert labeller.state == "close"
    labeller.act(4.0, s, sim)
    assert labeller.state == "press"  # 0.8 s closed with the handle held: press
    monkeypatch.setattr(door_op, "grasped", lambda sim, geoms: False)  # the policy let go
    states = []
    for k in range(5):
        labeller.act(5 + k / 15, s, sim)
        states.append(labeller.state)
    assert states[:4] == ["press"] * 4 and states[4] == "reach"  # 1/3 s lost: grasp again from here
    assert labeller._direct  # straight from the measured hand, not via home and the pre-grasp pose
    labeller.goto("pregrasp", 6.0)
    s = sim.reset(seed=1, base_xy_yaw=(g[0] - own.standoff_m - 0.2, g[1], 0.0))
    task.setup(sim)
    labeller.act(6.1, s, sim)
    assert labeller.state == "approach"  # the policy drove off


def test_the_door_labeller_labels_a_grasp_where_the_policys_hand_already_hovers_at_the_handle():
    # a policy whose open hand hovers a few cm from the handle, its base 8 cm off the standoff, got
    # "arm home, drive to the standoff" and "pull back to the pre-grasp" labels from the door labeller
    # (benchmarks/dagger_hover_labels.py); it is now labelled to reach the grasp from where the hand is
    import dataclasses

    task, op_cls, sim, wbc, s = start_task("door", 1)
    g = task.handle_point_world(op_cls.grasp_along_bar_m, 0.0, 0.0)
    labeller = op_cls(task, wbc)
    labeller.labelling = True
    s = sim.reset(seed=1, base_xy_yaw=(g[0] - labeller.standoff_m - 0.08, g[1], 0.0))
    task.setup(sim)
    labeller.act(0.0, s, sim)
    assert labeller.state == "approach"  # the hand is home: 8 cm off, the labeller drives on
    grasp_b, quat_b, _ = labeller._ee(sim, 0.0, 0.0)
    q_near = wbc.solve_arm_ik(np.asarray(s.arm_q, float), grasp_b - np.array([0.04, 0.0, 0.0]), quat_b)
    s_near = dataclasses.replace(s, t_s=s.t_s + 1 / 15, arm_q=q_near)  # the hand 4 cm in front of the grasp
    assert 0.03 < labeller.hand_error_m(s_near, grasp_b) < labeller.label_hand_near_m
    a = labeller.act(1 / 15, s_near, sim).action
    assert labeller.state == "reach" and a[6] > 0.03  # reach with the gripper open, not home
    label_ee_b = wbc.ee_pose_body(a[:6]).translation
    hand_ee_b = wbc.ee_pose_body(q_near).translation
    # the label moves from the measured hand towards the grasp point (rate-limited), not back
    assert np.linalg.norm(label_ee_b - grasp_b) < np.linalg.norm(hand_ee_b - grasp_b) - 0.005
    q_at = wbc.solve_arm_ik(q_near, grasp_b, quat_b)
    labeller.act(2 / 15, dataclasses.replace(s, t_s=s.t_s + 2 / 15, arm_q=q_at), sim)
    assert labeller.state == "close"  # the measured hand is at the grasp point: close


def test_the_door_grasp_scatter_moves_where_the_operator_parks_and_it_still_opens_the_door(tmp_path):
    # without a scatter the operator parks within millimetres of one pose relative to the bar, so its
    # demonstrations teach one fixed reach; with it the arm reaches the bar from a scattered stop
    import mujoco

    from fwbc.data.stream import read_stream
    from fwbc.teleop.door import DoorOperator

    plain, op_cls, _, wbc, _ = start_task("door", 20001)
    scattered, _, _, _, _ = start_task("door", 20001, task_params=("grasp_scatter_m=0.05",))
    assert {k: v for k, v in plain.values.items() if k != "grasp_scatter_m"} == {
        k: v for k, v in scattered.values.items() if k != "grasp_scatter_m"
    }  # the world's draws
    assert not np.any(op_cls(plain, wbc).grasp_offset_xy_m)
    offset = op_cls(scattered, wbc).grasp_offset_xy_m
    assert 0.01 < np.abs(offset).max() <= 0.05

    def bar_in_base_at_grasp(task_params, out):
        rec = run_episode("door", 0, 20001, out, cameras=False, task_params=task_params)
        task, *_ = start_task("door", 20001, task_params=task_params)
        st = read_stream(out / rec.stream)
        i = int(np.searchsorted(st["t_s"], rec.stage_times_s[1]))
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, st["gt_base_quat_wxyz"][i])
        return rec, (rot.reshape(3, 3).T @ (DoorOperator.grasp_point_world(task, 0.0, 0.0) - st["gt_base_pos"][i]))[:2]

    rec0, bar0 = bar_in_base_at_grasp((), tmp_path / "plain")
    rec1, bar1 = bar_in_base_at_grasp(("grasp_scatter_m=0.05",), tmp_path / "scattered")
    assert rec0.stage == 5 and rec1.stage == 5
    np.testing.assert_allclose(bar1 - bar0, -offset, atol=0.008)  # the base stopped offset, the hand still grasped


def test_the_door_guarded_reach_closes_where_the_palm_meets_the_bar_and_still_opens_the_door(tmp_path):
    # a timed reach stops at one depth, which a policy must judge from its cameras; the guarded one
    # advances until the palm meets the bar, so the demonstrations' cue to close is a felt contact
    from fwbc.data.stream import read_stream

    def push_before_grasp_n(task_params, out):
        rec = run_episode("door", 0, 20001, out, cameras=False, task_params=task_params)
        st = read_stream(out / rec.stream)
        before = (st["t_s"] > rec.stage_times_s[1] - 0.4) & (st["t_s"] <= rec.stage_times_s[1])
        return rec, float(np.linalg.norm(st["gt_wrench_ee"][before][:, :3], axis=1).max())

    rec0, f_timed = push_before_grasp_n((), tmp_path / "timed")
    rec1, f_guarded = push_before_grasp_n(("grasp_guarded=1",), tmp_path / "guarded")
    assert rec0.stage == 5 and rec1.stage == 5
    assert f_timed < 5.0 < f_guarded  # the timed hand closes around the bar; the guarded one pressed it first
    assert rec1.stage_times_s[1] > rec0.stage_times_s[1]  # the advance is slower than the timed reach


def test_the_wiping_labeller_presses_where_a_policy_stands_short_of_the_board():
    # the picked policies stood still 2–8 cm short of the operator's stop before the board, labelled
    # "drive on" (its own press starts within 1.5 cm); as a labeller it presses from there
    task, op_cls, sim, wbc, s = start_task("wipe", 1)
    own, labeller = op_cls(task, wbc), op_cls(task, wbc)
    labeller.labelling = True
    y0, y1, z0, z1 = task.stain_boxes()[0]
    inset = task.eraser_half_m[0] - own.grasp_offset_m
    stop_x = task.nominal_board_x_m - inset - own.board_reach_m
    for short_m, want in ((0.05, "press"), (0.15, "to_board")):  # within label_press_m, and beyond it
        s = sim.reset(seed=1, base_xy_yaw=(stop_x - short_m, (y0 + y1) / 2 + 0.04, 0.0))
        task.setup(sim)
        for op in (own, labeller):
            op.goto("to_board", 0.0)
            op.act(0.1, s, sim)
        assert (own.state, labeller.state) == ("to_board", want), short_m
