"""The one episode listing over a dataset folder and its subfolders; a truncated manifest is refused.
The frames' gripper latch (observation.gripper_held)."""

import json

import numpy as np
import pytest

from fwbc.data.collect import DatasetFileError, list_episodes


def _manifest(folder, episodes):
    folder.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps({"episode": e, "task": "touch", "stream": f"stream/ep_{e:06d}.parquet"}) for e in episodes]
    (folder / "manifest.jsonl").write_text("\n".join(lines) + "\n")


def test_lists_a_folder_and_optionally_its_subfolders(tmp_path):
    _manifest(tmp_path, [0])
    _manifest(tmp_path / "b", [0, 1])
    _manifest(tmp_path / "a", [2])
    assert [p.relative_to(tmp_path).as_posix() for p, _ in list_episodes(tmp_path)] == ["stream/ep_000000.parquet"]
    got = [(p.relative_to(tmp_path).as_posix(), r["episode"]) for p, r in list_episodes(tmp_path, subfolders=True)]
    assert got == [
        ("stream/ep_000000.parquet", 0),
        ("a/stream/ep_000002.parquet", 2),  # subfolders in name order
        ("b/stream/ep_000000.parquet", 0),
        ("b/stream/ep_000001.parquet", 1),
    ]
    assert list_episodes(tmp_path / "missing") == []
    (tmp_path / "a" / "manifest.jsonl").write_text('{"episode": 2, "task": "to')
    with pytest.raises(DatasetFileError, match="truncated"):
        list_episodes(tmp_path, subfolders=True)


def test_gripper_held_latches_after_a_held_grasp_and_not_on_a_passing_close():
    from fwbc.data.collect import GRIPPER_HELD_FRAMES, GripperHeldLatch, memory_sequences

    def gripper_held_sequence(q):
        return memory_sequences(q)["gripper_held"]

    open_m, eraser_m, empty_m = 0.04, 0.023, 0.0
    passing = [open_m] * 5 + [0.02] + [empty_m] * 20  # an empty close crosses the band in one frame
    assert not gripper_held_sequence(passing).any()
    short = [open_m] * 3 + [eraser_m] * (GRIPPER_HELD_FRAMES - 1) + [open_m] * 5
    assert not gripper_held_sequence(short).any()
    held = gripper_held_sequence([open_m] * 3 + [eraser_m] * GRIPPER_HELD_FRAMES + [open_m] * 5)
    assert held[: 3 + GRIPPER_HELD_FRAMES - 1].sum() == 0 and held[3 + GRIPPER_HELD_FRAMES - 1 :].all()  # and stays
    latch = GripperHeldLatch()
    assert [latch.update(q)["gripper_held"] for q in [np.nan] * 20] == [0.0] * 20  # NaN readings never latch


def test_gripper_held_age_counts_from_the_latch_and_is_full_after_ten_seconds():
    from fwbc.data.collect import GRIPPER_HELD_AGE_FULL_S, GRIPPER_HELD_FRAMES, POLICY_HZ, memory_sequences

    n_pre, n_full = 3, int(POLICY_HZ * GRIPPER_HELD_AGE_FULL_S)
    q = [0.04] * n_pre + [0.023] * (GRIPPER_HELD_FRAMES + n_full + 10) + [0.04] * 5  # holds, then lets go
    m = memory_sequences(q)
    latched = n_pre + GRIPPER_HELD_FRAMES - 1  # the frame the bit rises on
    assert m["gripper_held_age"][: latched + 1].sum() == 0.0  # 0 before the latch and on its frame
    np.testing.assert_allclose(m["gripper_held_age"][latched + 1], 1 / n_full, rtol=1e-6)
    np.testing.assert_allclose(m["gripper_held_age"][latched + n_full :], 1.0)  # saturates, after release too
    assert np.all(np.diff(m["gripper_held_age"]) >= 0) and m["gripper_held_age"].dtype == np.float32
    # the 60 s age is the 10 s one scaled while neither is full, and not full when the 10 s one is
    before_full = slice(None, latched + n_full)
    np.testing.assert_allclose(m["gripper_held_age60"][before_full], m["gripper_held_age"][before_full] / 6, rtol=1e-5)
    assert 0.15 < m["gripper_held_age60"][-1] < 0.2  # 11 s after the latch


def test_held_base_displacement_is_the_command_integrated_since_the_latch():
    from fwbc.data.collect import GRIPPER_HELD_FRAMES, POLICY_HZ, memory_sequences

    n_pre, n_after = 3, 30  # 2 s after the latch at 15 Hz
    q = [0.04] * n_pre + [0.023] * (GRIPPER_HELD_FRAMES + n_after)
    n = len(q)
    nom = np.tile([0.3, -0.2, 0.0], (n, 1))  # driving before the latch too: it does not count
    m = memory_sequences(q, nom)
    latched = n_pre + GRIPPER_HELD_FRAMES - 1
    assert np.all(m["held_base_dx"][: latched + 1] == 0.5) and np.all(m["held_base_dy"][: latched + 1] == 0.5)
    steps = n - 1 - latched  # frames integrated after the latch
    np.testing.assert_allclose(m["held_base_dx"][-1], 0.5 + 0.3 * steps / POLICY_HZ / 2, rtol=1e-5)
    np.testing.assert_allclose(m["held_base_dy"][-1], 0.5 - 0.2 * steps / POLICY_HZ / 2, rtol=1e-5)
    # a quarter turn right after the latch: driving "ahead" afterwards moves the base aside (−y)
    turn = np.zeros((n, 3))
    turn[latched + 1 : latched + 16, 2] = -np.pi / 2  # 15 frames = 1 s at −90°/s
    turn[latched + 16 :, 0] = 0.3
    m = memory_sequences(q, turn)
    ahead = 0.3 * (n - (latched + 16)) / POLICY_HZ  # rows latched + 16 … n − 1
    np.testing.assert_allclose([m["held_base_dx"][-1], m["held_base_dy"][-1]], [0.5, 0.5 - ahead / 2], atol=1e-5)
    # bounded under any input: NaN commands count as standing still, far drives clip to [0, 1]
    wild = np.tile([np.nan, 1e6, np.inf], (n, 1))
    m = memory_sequences(q, wild)
    assert np.all(np.isfinite(m["held_base_dx"])) and m["held_base_dx"].min() >= 0 and m["held_base_dy"].max() <= 1
