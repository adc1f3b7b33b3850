"""WL&Arm-Sim collection: LeRobot round trip with frame/stream alignment, crash safety and resume,
clear errors for damaged files, the paper's mix, and force intent kept out of model inputs."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fwbc.data.collect import (
    ACTION_NAMES,
    METADATA_ONLY_COLUMNS,
    STATE_NAMES,
    DatasetFileError,
    dataset_info,
    export_lerobot,
    lerobot_features,
    read_manifest,
)
from fwbc.data.stream import StreamFileError, read_stream
from fwbc.interaction import contact_descriptor_batch
from fwbc.runtime.collect import PAPER_MIX, collect, plan_episodes
from fwbc.runtime.episode import run_episode


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("wlarm")
    collect(out, task="calib", episodes=1, seed=5, cameras=True, image_px=48, progress=False)
    return out


def test_lerobot_roundtrip_and_frame_stream_alignment(dataset):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("fwbc/wlarm_sim", root=dataset / "lerobot")
    row = read_manifest(dataset)[0]
    st = read_stream(dataset / row["stream"])
    assert ds.meta.fps == 15 and len(ds) == row["n_frames"] > 150
    d_gt, _ = contact_descriptor_batch(st["gt_tau_ext"])
    for j in (0, 7, len(ds) // 2, len(ds) - 1):
        fr = ds[j]
        tick = int(fr["stream_tick"])
        assert tick == int(np.floor(j * 200 / 15 + 1e-9)) or tick == int(np.ceil(j * 200 / 15 - 1e-9))
        assert abs(float(fr["stream_t_s"]) - st["t_s"][tick]) < 1e-4
        assert abs(st["t_s"][tick] - j / 15) <= 1 / 200 + 1e-9  # latest tick not after the frame time
        np.testing.assert_allclose(fr["observation.state"][:6].numpy(), st["arm_q"][tick], atol=1e-6)
        np.testing.assert_allclose(fr["action"][:6].numpy(), st["arm_q_des"][tick], atol=1e-5)
        np.testing.assert_allclose(fr["action"][7:10].numpy(), st["base_cmd_nom"][tick], atol=1e-6)
        hist, mask = fr["observation.interaction_gt"].numpy(), fr["observation.interaction_gt_mask"].numpy()
        if mask[-1]:  # the newest sample of the causal window is this tick's descriptor
            np.testing.assert_allclose(hist[-1], d_gt[tick], rtol=1e-4, atol=1e-5)
        assert fr["observation.images.hand"].shape == (3, 48, 48)
        assert fr["task"] == "hold the 0.36 kg payload" or fr["task"] == "hold the 0.72 kg payload"
    assert st["payload_kg"][0] in (0.36, 0.72)


def test_live_observation_equals_the_training_frame(dataset, tmp_path):
    """Replaying a collected episode, the observation the runtime builds live is what training reads:
    LeRobot's frame (state, images, ground-truth history and mask exactly) and the estimated history
    that `fwbc.policy.data` rebuilds from the stream (≤ 1e-6, mask exactly)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from fwbc.data.checkpoint import shipped
    from fwbc.estimation.hsr_force import HSRForce
    from fwbc.policy.data import estimated_histories

    row = read_manifest(dataset)[0]
    live = run_episode(
        row["task"], 0, row["seed"], tmp_path, cameras=True, image_px=48, estimator=HSRForce.load(shipped("hsr_force"))
    )
    assert live.n_ticks == row["n_ticks"]
    fr = np.load(tmp_path / live.frames)
    ds = LeRobotDataset("fwbc/wlarm_sim", root=dataset / "lerobot")
    est_v, est_m = estimated_histories(dataset, progress=False)[row["episode"]]
    assert len(ds) == len(fr["state"]) == len(est_v)
    for j in range(0, len(ds), 17):
        item = ds[j]
        assert np.array_equal(item["observation.state"].numpy(), fr["state"][j])
        assert np.array_equal(item["observation.interaction_gt"].numpy(), fr["interaction_gt"][j])
        assert np.array_equal(item["observation.interaction_gt_mask"].numpy(), fr["interaction_gt_mask"][j])
        for c in ("base", "hand", "third"):  # LeRobot stores lossless images: CHW float in [0, 1]
            stored = np.round(item[f"observation.images.{c}"].numpy().transpose(1, 2, 0) * 255)
            assert np.abs(stored - fr[c][j]).max() <= 1.0
        assert np.array_equal(est_m[j], fr["interaction_est_mask"][j])
        np.testing.assert_allclose(est_v[j], fr["interaction_est"][j], atol=1e-6)


def test_force_intent_is_never_a_model_input():
    model_inputs = [k for k in lerobot_features(96) if k.startswith("observation.")]  # what a policy reads
    names = set(STATE_NAMES) | set(ACTION_NAMES) | set(model_inputs)
    for col in METADATA_ONLY_COLUMNS:
        assert not any(col in n for n in names), col


def test_info_and_damaged_files(dataset, tmp_path):
    info = dataset_info(dataset)
    assert info["episodes"] == 1 and info["lerobot"] and info["composition"] == {"calib": 1.0}
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    frames = broken / read_manifest(broken)[0]["frames"]
    frames.write_bytes(frames.read_bytes()[:1000])
    with pytest.raises(DatasetFileError, match=frames.name):
        dataset_info(broken)
    stream = broken / read_manifest(broken)[0]["stream"]
    stream.write_bytes(stream.read_bytes()[:500])
    with pytest.raises(StreamFileError, match=stream.name):
        dataset_info(broken)
    (broken / "manifest.jsonl").write_text('{"episode": 0, "task"')
    with pytest.raises(DatasetFileError, match="manifest.jsonl"):
        read_manifest(broken)


def test_killed_collection_keeps_finished_episodes_and_resumes(tmp_path):
    out = tmp_path / "ds"
    cmd = [
        sys.executable,
        "-m",
        "fwbc.cli",
        "collect",
        "--task",
        "touch",
        "--episodes",
        "2",
        "--seed",
        "1",
        "--out",
        str(out),
        "--no-cameras",
        "--no-lerobot",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    manifest = out / "manifest.jsonl"
    # kill it as soon as the first episode is finished: it is then inside the second one (an episode
    # takes seconds; the manifest is polled every 20 ms), wherever it has got to there
    while proc.poll() is None and not (manifest.exists() and manifest.read_text().count("\n") >= 1):
        time.sleep(0.02)
    assert proc.poll() is None, "collect ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    rows = read_manifest(out)
    assert len(rows) == 1
    first = (out / rows[0]["stream"]).read_bytes()
    assert len(read_stream(out / rows[0]["stream"])["t_s"]) == rows[0]["n_ticks"]
    with pytest.raises(ValueError, match="--resume"):
        collect(out, task="touch", episodes=2, seed=1, cameras=False, export=False, progress=False)
    rows = collect(out, task="touch", episodes=2, seed=1, cameras=False, export=False, resume=True, progress=False)
    assert [r["episode"] for r in rows] == [0, 1]
    assert (out / rows[0]["stream"]).read_bytes() == first  # the finished episode was not touched
    assert not list(out.glob("*/*.tmp*"))
    with pytest.raises(ValueError, match="different settings"):
        collect(out, task="touch", episodes=3, seed=1, cameras=False, export=False, resume=True, progress=False)


def test_paper_mix_composition():
    plan = plan_episodes(None, "paper", 200, seed=0)
    assert len(plan) == 200 and len({p[2] for p in plan}) == 200  # distinct seeds
    counts = {k: sum(p[1] == k for p in plan) for k in PAPER_MIX}
    for k, share in PAPER_MIX.items():
        assert abs(counts[k] - share * 200) <= 1
    assert plan == plan_episodes(None, "paper", 200, seed=0)  # deterministic, so resume re-derives it
    with pytest.raises(ValueError):
        plan_episodes("dance", None, 3, 0)


def test_two_workers_give_the_one_worker_folder_episode_for_episode(tmp_path):
    """Episodes in two processes, the LeRobot export written while they run, and the same export
    written as two shards merged by LeRobot's aggregate_datasets (the path of more workers or Ray):
    the same manifest, streams, frames and LeRobot frames as one worker."""

    kw = dict(task="touch", episodes=3, seed=3, cameras=True, image_px=16, progress=False)
    one, two = tmp_path / "one", tmp_path / "two"
    collect(one, **kw)
    collect(two, workers=2, **kw)
    rows1, rows2 = read_manifest(one), read_manifest(two)
    assert [r["episode"] for r in rows2] == [0, 1, 2] and rows1 == rows2
    for r in rows1:
        a, b = read_stream(one / r["stream"]), read_stream(two / r["stream"])
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)
    _same_lerobot(one, two, 3)
    export_lerobot(two, rows2, 16, workers=2)
    _same_lerobot(one, two, 3)
    assert not (two / "lerobot_shards.tmp").exists()


def _same_lerobot(one, two, episodes, stride=7):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    d1, d2 = (
        LeRobotDataset("fwbc/wlarm_sim", root=one / "lerobot"),
        LeRobotDataset("fwbc/wlarm_sim", root=two / "lerobot"),
    )
    assert len(d1) == len(d2) and d1.meta.total_episodes == d2.meta.total_episodes == episodes
    for j in range(0, len(d1), stride):
        f1, f2 = d1[j], d2[j]
        for k, v in f1.items():
            assert (v == f2[k]) if isinstance(v, str) else np.array_equal(np.asarray(v), np.asarray(f2[k])), k


def test_two_workers_without_cameras_export_while_collecting(tmp_path):
    """Without cameras the export is written as the episodes finish (in episode order, whatever
    order they finish in): the same LeRobot frames as one worker, and from a resumed folder too."""
    kw = dict(task="touch", episodes=3, seed=4, cameras=False, progress=False)
    one, two, resumed = tmp_path / "one", tmp_path / "two", tmp_path / "resumed"
    rows = collect(one, **kw)
    assert collect(two, workers=2, **kw) == rows
    collect(resumed, export=False, **kw)  # every episode already there: the export is fed from the manifest
    collect(resumed, workers=2, resume=True, **kw)
    for d in (two, resumed):
        _same_lerobot(one, d, 3, stride=5)
        assert not (d / "lerobot.tmp").exists()


def test_dagger_episode_records_the_operators_labels_while_the_policy_drives(tmp_path):
    from fwbc.data.collect import load_frames
    from fwbc.data.stream import read_stream

    kw = dict(cameras=True, image_px=64, max_seconds=2.0)
    plain = run_episode("door", 0, 11, tmp_path / "op", **kw)
    dag = run_episode("door", 0, 11, tmp_path / "dagger", dagger="tiny_none", **kw)
    assert dag.dagger == "tiny_none" and plain.dagger == ""
    fo, fd = load_frames(tmp_path / "op" / plain.frames), load_frames(tmp_path / "dagger" / dag.frames)
    np.testing.assert_array_equal(fd["action"][0], fo["action"][0])  # same first state: the same label
    st = read_stream(tmp_path / "dagger" / dag.stream)
    assert all(str(x).startswith("dagger chunk") or str(x).startswith("dagger hold") for x in st["action_source"][20:])
    # the policy drives: the executed base command is not the operator's
    assert not np.allclose(st["base_cmd_nom"], read_stream(tmp_path / "op" / plain.stream)["base_cmd_nom"])
    with pytest.raises(ValueError, match="px cameras"):
        run_episode("door", 0, 11, tmp_path / "bad", dagger="tiny_none", cameras=True, image_px=32, max_seconds=0.5)


def test_max_seconds_caps_every_episode_and_is_a_setting(tmp_path):
    out = tmp_path / "cap"
    rows = collect(out, task="touch", episodes=2, seed=1, cameras=False, export=False, progress=False, max_seconds=1.5)
    assert [r["seconds"] for r in rows] == [1.5, 1.5] and all(r["n_ticks"] == 300 for r in rows)
    with pytest.raises(ValueError, match="different settings"):  # a resume may not change the cap
        collect(out, task="touch", episodes=2, seed=1, cameras=False, export=False, resume=True, progress=False)
    with pytest.raises(ValueError, match="max-seconds"):
        collect(tmp_path / "bad", task="touch", episodes=1, cameras=False, progress=False, max_seconds=0)


def test_dart_early_close_closes_the_executed_gripper_and_keeps_the_open_label(tmp_path):
    from fwbc.data.collect import load_frames
    from fwbc.runtime.actors import GRIPPER_TARGET, NoiseInjection

    noise = NoiseInjection.parse("close=1,duty=1")  # every free block closes the executed gripper
    assert noise.active and NoiseInjection.parse(noise.spec()) == noise
    r = run_episode("door", 0, 11, tmp_path / "close", noise=noise, cameras=False, max_seconds=3.0)
    fr, st = load_frames(tmp_path / "close" / r.frames), read_stream(tmp_path / "close" / r.stream)
    end = np.minimum(fr["tick"][1:] - 1, len(st["t_s"]) - 1)
    free = np.asarray(st["phase"])[end] == "free"
    label_open = fr["action"][:-1, GRIPPER_TARGET] > 0.03
    finger = np.asarray(st["gripper_q"])[end]
    sel = free & label_open
    assert sel.sum() > 20
    # after the gate's first frames the fingers are closed while the recorded label says open
    assert np.mean(finger[sel][10:] < 0.002) > 0.9


def test_dart_press_noise_acts_only_while_the_operator_presses_and_its_feel_corrects_it(tmp_path):
    # the extra force intent is executed as a virtual target while the operator presses, never
    # otherwise; the operator's own feel then holds the board's force near its 18 N, with a wider spread
    from fwbc.data.collect import load_frames
    from fwbc.runtime.actors import NoiseInjection

    noise = NoiseInjection.parse("press=50,duty=1")
    assert noise.active and NoiseInjection.parse(noise.spec()) == noise and "press=50" in noise.spec()
    kw = dict(cameras=False, max_seconds=30.0)
    plain = read_stream(tmp_path / "op" / run_episode("wipe", 0, 990, tmp_path / "op", **kw).stream)
    r = run_episode("wipe", 0, 990, tmp_path / "pn", noise=noise, **kw)
    noisy, fr = read_stream(tmp_path / "pn" / r.stream), load_frames(tmp_path / "pn" / r.frames)
    end = np.minimum(fr["tick"][1:] - 1, len(noisy["t_s"]) - 1)  # the last tick of each frame: its action is reached
    intent = np.linalg.norm(np.asarray(noisy["force_intent"]), axis=1)
    # a frame's target carries the offset only if the operator pressed when it was set and when it ended
    pressed = (intent[fr["tick"][:-1]] > 1.0) & (intent[end] > 1.0)
    idle = (intent[fr["tick"][:-1]] <= 1.0) & (intent[end] <= 1.0)
    arm_off = np.abs(np.asarray(noisy["arm_q_des"])[end] - fr["action"][:-1, 0:6]).max(axis=1)
    assert pressed.sum() > 60 and idle.sum() > 200
    # not pressing, the executed target differs from the label only by the frame's unfinished
    # interpolation (13.3 ticks per frame); pressing, by the extra force intent's Kp⁻¹Jᵀf
    assert np.median(arm_off[pressed][10:]) > 3 * np.median(arm_off[idle])
    pressing = [np.linalg.norm(np.asarray(st["force_intent"]), axis=1) > 1.0 for st in (plain, noisy)]
    # the free motion is the operator's own (no labelling rules without free-motion noise): same path to the press
    first = int(np.argmax(pressing[0]))
    assert first > 0 and int(np.argmax(pressing[1])) == first
    np.testing.assert_array_equal(np.asarray(plain["arm_q_des"])[:first], np.asarray(noisy["arm_q_des"])[:first])
    wrenches = (np.asarray(st["gt_wrench_ee"]) for st in (plain, noisy))
    fn = [np.linalg.norm(w[p, :3], axis=1) for w, p in zip(wrenches, pressing, strict=True)]
    assert 12 < np.median(fn[1]) < 24  # the feel still holds the operator's force
    assert fn[1].std() > 1.5 * fn[0].std() and np.mean(fn[1] > 35) > np.mean(fn[0] > 35)
    with pytest.raises(ValueError, match="s.d.s"):
        NoiseInjection.parse("press=-1")
    assert "press" not in NoiseInjection.parse("arm=0.04").spec()


def test_dart_demonstration_executes_noise_and_records_the_clean_action(tmp_path):
    from fwbc.data.collect import load_frames
    from fwbc.runtime.actors import NoiseInjection

    noise = NoiseInjection.parse("arm=0.04,base=0.05,yaw=0.1,duty=1")
    kw = dict(cameras=False, max_seconds=3.0)
    plain = run_episode("door", 0, 11, tmp_path / "op", **kw)
    dart = run_episode("door", 0, 11, tmp_path / "dart", noise=noise, **kw)
    again = run_episode("door", 0, 11, tmp_path / "again", noise=noise, **kw)
    fr, st = load_frames(tmp_path / "dart" / dart.frames), read_stream(tmp_path / "dart" / dart.stream)
    np.testing.assert_array_equal(fr["action"], load_frames(tmp_path / "again" / again.frames)["action"])  # per seed
    assert not np.array_equal(fr["action"], load_frames(tmp_path / "op" / plain.frames)["action"])
    end = np.minimum(fr["tick"][1:] - 1, len(st["t_s"]) - 1)  # the last tick of each frame: its action is reached
    free = np.asarray(st["phase"])[end] == "free"
    assert free.sum() > 20
    off = np.asarray(st["base_cmd_nom"])[end] - fr["action"][:-1, 7:10]  # executed minus recorded
    sd = off[free][10:].std(axis=0)  # after the first frames' ramp
    assert np.all(sd > 0.3 * np.array([0.05, 0.05, 0.1])) and np.all(sd < 2 * np.array([0.05, 0.05, 0.1]))
    arm_off = np.asarray(st["arm_q_des"])[end] - fr["action"][:-1, 0:6]
    assert 0.01 < arm_off[free][10:].std() < 0.08  # the arm target carries the noise too
    # the recorded arm label is the operator's own rate-limited plan: smoother than what was executed
    label, executed = fr["action"][:-1, 0:6][free], np.asarray(st["arm_q_des"])[end][free]
    step = lambda x: np.abs(np.diff(x, axis=0)).sum(axis=1).mean()  # noqa: E731
    assert step(label) < 0.7 * step(executed)
    with pytest.raises(ValueError, match="inject-noise"):
        NoiseInjection.parse("arm=0.04,speed=1")
    with pytest.raises(ValueError, match="close"):
        NoiseInjection.parse("arm=0.04,close=1.5")
    assert "close" not in noise.spec() and NoiseInjection.parse(noise.spec()) == noise
    with pytest.raises(ValueError, match="duty"):
        NoiseInjection.parse("arm=0.04,duty=2")
    with pytest.raises(ValueError, match="finite"):
        NoiseInjection.parse("arm=nan")
    assert not NoiseInjection.parse("").active
    with pytest.raises(ValueError, match="dagger"):
        collect(tmp_path / "bad", task="door", episodes=1, dagger="tiny_none", inject_noise="arm=0.04", progress=False)
    out = tmp_path / "dart_folder"
    collect(out, task="touch", episodes=1, cameras=False, export=False, progress=False, max_seconds=0.5)
    with pytest.raises(ValueError, match="different settings"):  # a resume may not add noise
        collect(
            out,
            task="touch",
            episodes=1,
            cameras=False,
            export=False,
            resume=True,
            progress=False,
            max_seconds=0.5,
            inject_noise="arm=0.04",
        )


def test_a_dagger_round_executes_the_policy_as_told_and_reproduces(tmp_path):
    # a DAgger round should visit the states the policy visits when validated (chunk length, sampling,
    # latency in sim time): with all three fixed, the same seed gives the same episode
    from fwbc.data.stream import read_stream
    from fwbc.runtime.actors import DaggerExec

    dx = DaggerExec(n_action_steps=3, noise_scale=0.0, latency_ms=70.0)
    kw = dict(cameras=True, image_px=64, max_seconds=2.0, dagger="tiny_none", dagger_exec=dx)
    a, b = (read_stream(tmp_path / d / run_episode("door", 0, 11, tmp_path / d, **kw).stream) for d in ("a", "b"))
    np.testing.assert_array_equal(a["base_cmd_nom"], b["base_cmd_nom"])
    chunks = {str(x).split(" @ ")[0] for x in a["action_source"] if "chunk" in str(x)}
    assert len(chunks) >= 9  # a new chunk every 3 frames of the 30 (the checkpoint's own: every 8)
    with pytest.raises(ValueError, match="dagger"):  # the settings belong to a DAgger round
        collect(tmp_path / "bad", task="touch", episodes=1, cameras=False, progress=False, dagger_exec=dx)
    for bad in (dict(n_action_steps=0), dict(noise_scale=float("nan")), dict(latency_ms=-1.0)):
        with pytest.raises(ValueError, match="must be"):
            DaggerExec(**bad)
