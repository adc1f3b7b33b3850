"""Every benchmark script publishes its figures the same way: `--json PATH` through
`fwbc.eval.report` (command, commit, date, machine beside the figures), or per-trial records of
its own (the resumable trial benchmarks)."""

from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
# trial benchmarks: a resumable OUT/trials.jsonl (+ table) instead of one figures file
TRIAL_RECORDS = {
    "closed_loop_shipped.py",
    "faults.py",
    "policy_recipe.py",
    "runtime_equivalence.py",
    "estimator_profiles.py",
}


def _load(name: str):
    """A benchmark script as a module (benchmarks/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_benchmark_writes_its_figures_through_the_one_helper():
    scripts = sorted(p for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))
    assert len(scripts) > 20
    for p in scripts:
        src = p.read_text()
        if p.name in TRIAL_RECORDS:
            assert "json" in src, p.name
            continue
        assert "add_json_arg(" in src and "write_figures(" in src, f"{p.name}: no --json through fwbc.eval.report"
        assert "json.dump(" not in src and ".write_text(json.dumps" not in src, f"{p.name}: writes JSON by hand"


def test_door_grasp_probe_sorts_closes_by_what_the_pads_hold():
    probe = _load("door_grasp_probe")

    def rows(finger_after_close_m: float, reopen_at: int | None = None) -> list[dict]:
        out = []
        for i in range(60):  # 20 Hz, 3 s; the command closes at row 10
            closed = 10 <= i and (reopen_at is None or i < reopen_at)
            finger = 0.04 if i < 10 else finger_after_close_m
            out.append(
                {
                    "t_s": i * 0.05,
                    "finger_cmd_m": 0.0 if closed else 0.04,
                    "finger_m": finger,
                    "hand_from_grasp_m": [0.03, 0.0, 0.04],
                }
            )
        return out

    on_air = probe.closes(rows(0.0))
    assert len(on_air) == 1 and on_air[0]["t_s"] == 0.5 and on_air[0]["reopened_after_s"] is None
    assert abs(on_air[0]["hand_from_grasp_cm"] - 5.0) < 1e-9
    assert probe.outcome(2, on_air) == "closed on air"
    held = probe.closes(rows(0.01, reopen_at=40))
    assert abs(held[0]["reopened_after_s"] - 1.5) < 1e-9 and probe.outcome(2, held) == "grasp lost"
    # reopened within the second: the stroke is read before the reopen (open fingers are no grasp)
    flip = probe.closes(rows(0.0, reopen_at=12))
    assert flip[0]["finger_closed_m"] == 0.0 and probe.outcome(2, flip) == "closed on air"
    assert probe.outcome(2, probe.closes(rows(0.04))) == "closed on air"  # stroke 4 cm: never closed
    assert probe.outcome(1, on_air) == "closed on air"  # read from the closes, not the Grasp stage
    assert probe.outcome(3, on_air) == "reached Manipulate" and probe.outcome(0, on_air) == "before Approach"
    assert probe.outcome(2, []) == "no close at the handle"
    far = probe.closes(rows(0.0))
    far[0]["hand_from_grasp_cm"] = 30.0  # a close in mid-air on the way
    assert probe.outcome(1, far) == "no close at the handle"


def test_door_close_offsets_reads_the_first_close_at_the_handle_and_the_arm_then(tmp_path, monkeypatch):
    import sys

    import numpy as np

    monkeypatch.syspath_prepend(str(BENCHMARKS))  # the script imports door_grasp_probe beside it
    mod = _load("door_close_offsets")
    sys.modules.pop("door_grasp_probe", None)
    t = np.arange(0.0, 2.0, 0.005)
    q = np.zeros((len(t), 6))
    streams = {
        1: {"t_s": t, "arm_q": q, "arm_q_des": q + 0.01, "arm_dq": q, "gt_base_vel": np.zeros((len(t), 6))},
        2: {"t_s": t, "arm_q": q, "arm_q_des": q + 0.1, "arm_dq": q + 1.0, "gt_base_vel": np.ones((len(t), 6))},
    }
    for seed in streams:
        (tmp_path / f"seed{seed}" / "stream").mkdir(parents=True)
        (tmp_path / f"seed{seed}" / "stream" / "ep_000000.parquet").touch()
        t20 = np.arange(0.0, 2.0, 0.05)  # the probe's 20 Hz rows: seed 1's hand reaches x = 0, seed 2's stops at -3 cm
        x_m = np.minimum(-0.05 + 0.05 * t20, 0.0) if seed == 1 else np.full(len(t20), -0.03)
        np.savez(tmp_path / f"seed{seed}" / "probe_rows.npz", t_s=t20, hand_from_grasp_m=np.c_[x_m, 0 * t20, 0 * t20])
    monkeypatch.setattr(mod, "read_stream", lambda p: streams[int(p.parts[-3].removeprefix("seed"))])

    def close(t_s, cm, held):
        return {"t_s": t_s, "hand_from_grasp_cm": cm, "hand_from_grasp_xyz_cm": [-cm, 0.0, 0.0], "bar_in_pads": held}

    record = {
        "trials": [
            {"seed": 1, "closes": [close(0.2, 30.0, False), close(0.5, 1.0, True), close(0.9, 4.0, False)]},
            {"seed": 2, "closes": [close(1.0, 4.0, False)]},
            {"seed": 3, "closes": []},  # no close: no stream read
        ]
    }
    rows = mod.first_closes(record, tmp_path)
    assert len(rows["bar held"]) == 1 and len(rows["on air"]) == 1  # the 30 cm close and the later one skipped
    held, air = rows["bar held"][0], rows["on air"][0]
    assert held[:3] == [-1.0, 0.0, 0.0] and abs(held[3] - 0.01 * np.sqrt(6)) < 1e-12 and held[4] == 0.0
    assert abs(air[3] - 0.1 * np.sqrt(6)) < 1e-12 and abs(air[4] - np.sqrt(6)) < 1e-12
    assert abs(air[5] - np.sqrt(2)) < 1e-12  # the base speed from vx, vy only
    assert abs(held[6]) < 1e-9 and held[7] == 0.0  # at x = 0 by 0.5 s after the 0.5 s close
    assert abs(air[6] + 3.0) < 1e-9 and abs(air[7] + 3.0) < 1e-9  # stays 3 cm short


def test_door_reach_depth_puts_world_points_in_the_base_frame(monkeypatch):
    import sys

    import numpy as np

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    mod = _load("door_reach_depth")
    sys.modules.pop("door_grasp_probe", None)
    sys.modules.pop("door_close_offsets", None)
    yaw90 = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])  # base facing world +y
    np.testing.assert_allclose(mod.world_to_base_xy([1.0, 3.0, 0.7], [1.0, 2.0, 0.4], yaw90), [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(mod.world_to_base_xy([0.0, 2.0, 0.4], [1.0, 2.0, 0.4], yaw90), [0.0, 1.0], atol=1e-12)


def test_door_push_stalls_sorts_manipulate_stops_by_what_the_base_did(monkeypatch):
    import sys

    import numpy as np

    monkeypatch.syspath_prepend(str(BENCHMARKS))  # the script imports door_close_offsets beside it
    mod = _load("door_push_stalls")
    for name in ("door_close_offsets", "door_grasp_probe"):
        sys.modules.pop(name, None)
    t = np.arange(0.0, 40.0, 1 / 200)
    wall_x = 1.6

    def stream(manipulate_at_s, end_x_m, cmd_vx, moving):
        n = len(t)
        stage = np.where(t >= manipulate_at_s, 3, 2)
        pos = np.zeros((n, 3))
        pos[:, 0] = np.linspace(1.0, end_x_m, n)
        vel = np.zeros((n, 6))
        vel[:, 0] = 0.1 if moving else 0.0
        cmd = np.zeros((n, 3))
        cmd[:, 0] = cmd_vx
        return {"t_s": t, "stage": stage, "gt_base_pos": pos, "gt_base_vel": vel, "base_cmd_exec": cmd}

    cross_x = wall_x + mod.Door.wall_thickness_m + mod.Door.cross_margin_m
    through = mod.classify(stream(10.0, cross_x + 0.5, 0.3, True), wall_x, 40.0)
    assert through["kind"] == "body through, hand off"
    wedged = mod.classify(stream(10.0, 1.6, 0.13, False), wall_x, 40.0)
    assert wedged["kind"] == "wedged" and abs(wedged["wedged_s"] - 30.0) < 0.01
    assert mod.classify(stream(10.0, 1.6, 0.0, False), wall_x, 40.0)["kind"] == "stopped"  # no forward command
    late = mod.classify(stream(30.0, 1.2, 0.13, True), wall_x, 40.0)
    assert late["kind"] == "out of time" and late["wedged_s"] == 0.0 and abs(late["manipulate_t_s"] - 30.0) < 1e-9


def test_wipe_pick_closes_reads_a_close_on_the_eraser_the_latch_and_a_close_on_air():
    import numpy as np

    mod = _load("wipe_pick_closes")
    t = np.arange(0.0, 12.0, 1 / 200)
    finger = np.full(len(t), 0.040)
    finger[(t >= 5.0) & (t < 5.9)] = 0.0233  # the eraser between the pads for 0.9 s, then open again
    finger[(t >= 8.0) & (t < 9.0)] = 0.0001  # closed on air
    frame_t = np.arange(0.0, 12.0, 1 / 15)
    frames = {"t_s": frame_t, "gripper_held": (frame_t >= 5.53).astype(float), "chunk_t_ready_s": [4.9, 5.9, 6.9]}
    got = mod.closes({"t_s": t, "stage": np.ones(len(t), int), "gripper_q": finger[:, None]}, frames)
    assert [round(c["t_s"], 2) for c in got["closes"]] == [5.0, 8.0]
    assert abs(got["closes"][0]["stroke_mm"] - 23.3) < 1e-6 and got["closes"][1]["stroke_mm"] < 1
    assert abs(got["closes"][0]["closed_s"] - 0.895) < 0.01 and got["final_stage"] == 1
    # the latch is the first frame the loop logged at 1; the chunk after it is the first ready since
    assert abs(got["latch_t_s"] - frame_t[frame_t >= 5.53][0]) < 1e-12 and got["first_chunk_after_latch_s"] == 5.9
    never = mod.closes(
        {"t_s": t, "stage": np.ones(len(t), int), "gripper_q": np.where(t > 8, 0.0001, 0.04)},
        {"t_s": frame_t, "gripper_held": np.zeros(len(frame_t))},
    )
    assert never["latch_t_s"] is None and never["first_chunk_after_latch_s"] is None and len(never["closes"]) == 1


def test_stroke_trace_keeps_the_presses_on_the_board_and_reads_the_raster_rows():
    import numpy as np

    from fwbc.runtime.tasks import make_task

    mod = _load("stroke_trace")
    task, _ = make_task("wipe", 3, variant="id")
    n = 400
    z = np.where(np.arange(n) < 200, 0.70, 0.74)  # two rows of 1 s each
    z[:20] = 0.66  # a brush of 0.1 s: no row
    hand = np.stack([task.face_x(z) - 0.03, np.linspace(0.0, 0.2, n), z], axis=1)
    force = np.outer(np.full(n, 15.0), -task.face_normal_world())  # 15 N pushing E back off the board
    hand[300:, 0] -= 0.3  # the same force 30 cm in front of the board: the table, not the board
    normal_n, touch = mod.board_presses(task, hand, force)
    assert np.allclose(normal_n, 15.0) and touch[:300].all() and not touch[300:].any()
    assert mod.raster_rows(hand[touch, 2]) == [70, 74]


def _wipe_trial(seed: int, cleaned: float, peak_n: float, stages=(1, 1, 0, 0, 0)) -> dict:
    m = {"cleaned_fraction": cleaned, "board_marked": 0.0, "max_normal_force_n": peak_n}
    m.update(touch_s=2.0 if peak_n > 1 else 0.0, in_window_s=1.0 if peak_n > 1 else 0.0)
    return {"variant": "fi", "task": "wipe", "seed": seed, "stages": list(stages), "fell": False, "metrics": m}


def _write(path: Path, trials: list[dict]) -> Path:
    import json

    path.mkdir(parents=True, exist_ok=True)
    (path / "trials.jsonl").write_text("".join(json.dumps(t) + "\n" for t in trials))
    return path


def test_paired_records_pairs_by_common_seed_and_pools_over_pairs(tmp_path):
    pr = _load("paired_records")
    c0 = _write(tmp_path / "c0", [_wipe_trial(1, 0.1, 0.0), _wipe_trial(2, 0.2, 40.0), _wipe_trial(3, 0.0, 0.0)])
    n0 = _write(tmp_path / "n0", [_wipe_trial(1, 0.3, 20.0), _wipe_trial(2, 0.2, 40.0)])  # seed 3 missing: unpaired
    c1 = _write(tmp_path / "c1", [_wipe_trial(1, 0.5, 30.0), _wipe_trial(2, 0.5, 30.0)])
    n1 = _write(tmp_path / "n1", [_wipe_trial(1, 0.5, 30.0), _wipe_trial(2, 0.9, 30.0, stages=(1, 1, 1, 0, 0))])
    out = pr.paired([(str(c0), str(n0)), (str(c1), str(n1))])
    p0, p1 = out["pairs"]
    assert p0["n_seeds"] == 2
    assert abs(p0["metrics"]["cleaned"]["diff"] - 0.1) < 1e-12  # (+0.2 + 0) / 2
    assert p0["metrics"]["touched"]["diff"] == 0.5 and p0["metrics"]["peak_n"]["diff"] == 10.0
    assert p1["metrics"]["stage3"]["diff"] == 0.5 and p1["metrics"]["stage3"]["new_mean"] == 0.5
    lo, hi = out["pooled"]["cleaned"]["ci95"]
    assert abs(out["pooled"]["cleaned"]["diff"] - 0.15) < 1e-12 and lo <= 0.15 <= hi
    assert out["pooled"]["cleaned"]["n_trials"] == 4


def test_paired_records_refuses_truncated_or_disjoint_records(tmp_path):
    import pytest

    pr = _load("paired_records")
    a = _write(tmp_path / "a", [_wipe_trial(1, 0.1, 0.0)])
    b = _write(tmp_path / "b", [_wipe_trial(2, 0.1, 0.0)])
    with pytest.raises(ValueError, match="no seed in common"):
        pr.paired([(str(a), str(b))])
    (b / "trials.jsonl").write_text((b / "trials.jsonl").read_text()[:-20])
    with pytest.raises(ValueError, match="truncated"):
        pr.read_record(b)
    with pytest.raises(FileNotFoundError):
        pr.read_record(tmp_path / "nothing")


def test_wipe_stain_height_rebuilds_each_trials_stain_and_splits_by_the_band(tmp_path, monkeypatch):
    import numpy as np
    import pytest

    from fwbc.runtime.tasks import make_task

    monkeypatch.syspath_prepend(str(BENCHMARKS))  # the script imports paired_records beside it
    mod = _load("wipe_stain_height")
    trials = [_wipe_trial(s, c, f) for s, c, f in ((33000, 0.5, 40.0), (33003, 0.0, 45.0), (33007, 0.1, 50.0))]
    trials.append(_wipe_trial(33010, 0.0, 0.0))  # never touched: listed, not counted
    for t, fam in zip(trials, ("id", "id", "ood", "ood"), strict=True):
        t["metrics"]["stain_family"] = fam
    out = mod.stain_height([str(_write(tmp_path / "r", trials))], band_m=(0.70, 0.75))
    assert out["n_trials"] == 4 and out["n_touched"] == 3
    task, _ = make_task("wipe", 33003, variant="id")
    b = np.array(task.stain_boxes(margin_m=0.0))
    row = next(r for r in out["trials"] if r["seed"] == 33003)
    assert row["z_min"] == pytest.approx(b[:, 2].min()) and row["z_max"] == pytest.approx(b[:, 3].max())
    # the stains: 33000 z 0.67-0.77 and 33003 z 0.57-0.71 reach the band, 33007 z 0.51-0.65 does not
    assert out["cleaned_stain_reaches_band"] == {"mean": pytest.approx(0.25), "n": 2}
    assert out["cleaned_stain_misses_band"] == {"mean": pytest.approx(0.1), "n": 1}
    z_centres = [0.72, 0.64, 0.58]  # of the three touched trials; the untouched one (0.51) is left out
    r, (lo, hi) = out["corr_cleaned_z_centre"]["r"], out["corr_cleaned_z_centre"]["ci95"]
    assert r == pytest.approx(np.corrcoef(z_centres, [0.5, 0.0, 0.1])[0, 1], abs=0.02)
    assert -1 <= lo <= hi <= 1
    door = [dict(t, task="door") for t in trials]
    with pytest.raises(ValueError, match="not wiping"):
        mod.stain_height([str(_write(tmp_path / "door", door))])
    trials[0]["task"] = "door"
    with pytest.raises(ValueError, match="one variant and task"):
        mod.stain_height([str(_write(tmp_path / "mixed", trials))])
