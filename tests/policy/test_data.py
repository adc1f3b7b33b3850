import numpy as np
import pytest
import torch

from fwbc.data.checkpoint import shipped
from fwbc.data.stream import read_stream
from fwbc.estimation.hsr_force import HSRForce
from fwbc.policy.data import PolicyDataError, PolicyDataset, episode_histories, split_episodes


def test_estimated_history_is_causal(policy_dataset):
    """Changing the stream after a frame's time leaves that frame's force history unchanged, and the
    newest sample is the latest tick not after the frame."""
    st = read_stream(next((policy_dataset / "stream").glob("*.parquet")))
    est = HSRForce.load(shipped("hsr_force"))
    frames_t = np.arange(0.2, st["t_s"][-1], 1 / 15)
    v0, m0 = episode_histories(est, st, frames_t)
    cut = len(frames_t) // 2
    later = st["t_s"] > frames_t[cut]
    st2 = {k: (np.where(later[:, None], a + 3.0, a) if k == "arm_tau_meas" else a) for k, a in st.items()}
    v1, m1 = episode_histories(est, st2, frames_t)
    assert np.array_equal(v0[: cut + 1], v1[: cut + 1]) and np.array_equal(m0[: cut + 1], m1[: cut + 1])
    assert not np.allclose(v0[cut + 2 :], v1[cut + 2 :])  # later frames do see it
    assert m0[5:].all()


def test_dataset_items_carry_both_histories(policy_dataset):
    ds = PolicyDataset(policy_dataset, chunk_size=15, episodes=[0], progress=False)
    item = ds[len(ds) // 2]
    assert item["action"].shape == (15, 16) and item["action_is_pad"].shape == (15,)
    for tag in ("est", "gt"):
        assert item[f"observation.interaction_{tag}"].shape == (13, 2)
        assert item[f"observation.interaction_{tag}_mask"].shape == (13,)
    assert (policy_dataset / "interaction_est").is_dir()  # cached once per folder and estimator


def test_split_and_bad_folders(tmp_path):
    assert split_episodes(10) == (list(range(8)), [8, 9])
    with pytest.raises(PolicyDataError):
        split_episodes(1)
    with pytest.raises(PolicyDataError, match="LeRobot export"):
        PolicyDataset(tmp_path, chunk_size=15)


def test_normalisation_statistics_come_from_training_episodes_only(policy_dataset):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from fwbc.policy.data import split_episodes, train_stats

    ds = LeRobotDataset("fwbc/wlarm_sim", root=policy_dataset / "lerobot")
    train, held = split_episodes(ds.meta.total_episodes, 0.34)
    assert held  # something is held out
    stats = train_stats(ds.meta, ds.hf_dataset, train)
    ep = np.asarray(ds.hf_dataset["episode_index"])
    for key in ("observation.state", "action"):
        x = np.stack([np.asarray(v) for v in ds.hf_dataset[key]])
        np.testing.assert_allclose(stats[key]["mean"], x[np.isin(ep, train)].mean(axis=0), rtol=1e-5, atol=1e-6)
        assert int(np.asarray(stats[key]["count"]).reshape(-1)[0]) == int(np.isin(ep, train).sum())
        assert not np.allclose(stats[key]["mean"], np.asarray(ds.meta.stats[key]["mean"]))  # LeRobot's: all episodes


@pytest.mark.parametrize("episodes", [None, [0, 2]])
def test_in_memory_items_equal_lerobots(policy_dataset, episodes):
    """Every key the policy reads, for frames at episode starts, ends (padded chunks) and between."""
    lr = PolicyDataset(policy_dataset, 15, episodes=episodes, progress=False)
    mem = PolicyDataset(policy_dataset, 15, episodes=episodes, progress=False, in_memory=True)
    assert len(lr) == len(mem)
    ends = np.cumsum([len(f["action"]) for f in mem.memory[0]])
    for i in sorted({0, 1, len(lr) // 2, len(lr) - 1, *(ends - 1), *(ends[:-1]), *(ends - 5)}):
        a, b = lr[i], mem[i]
        for k, v in b.items():
            if k == "task":
                assert v == a[k]
            else:
                assert v.dtype == a[k].dtype and torch.equal(v.reshape(a[k].shape), a[k]), (i, k)
        assert b["action_is_pad"].any() == a["action_is_pad"].any()


def test_history_cache_survives_a_concurrent_writer_and_truncation(policy_dataset, monkeypatch):
    """Two trainings that fill one folder's cache at the same time both finish (a shared temporary name
    let the first rename take the second's file away), and a truncated cache is recomputed, not fatal."""
    import os

    import fwbc.policy.data as data

    cache_dir = policy_dataset / "interaction_est"
    for f in cache_dir.glob("*.npz") if cache_dir.exists() else []:
        f.unlink()
    real_replace, nested = os.replace, []

    def replace_after_another_writer(src, dst):
        if not nested:  # the other training writes and renames its cache in between
            nested.append(1)
            data.estimated_histories(policy_dataset, progress=False)
        real_replace(src, dst)

    monkeypatch.setattr(data.os, "replace", replace_after_another_writer)
    first = data.estimated_histories(policy_dataset, progress=False)
    monkeypatch.setattr(data.os, "replace", real_replace)
    (cache,) = cache_dir.glob("*.npz")  # one cache, no temporary files left behind
    cache.write_bytes(cache.read_bytes()[:100])  # truncated, as by a kill mid-write on another filesystem
    with pytest.warns(UserWarning, match="unreadable cache"):
        again = data.estimated_histories(policy_dataset, progress=False)
    assert set(again) == set(first)
    for e in first:
        np.testing.assert_array_equal(again[e][0], first[e][0])
        np.testing.assert_array_equal(again[e][1], first[e][1])
    with np.load(cache) as z:  # rewritten whole
        assert len(z.files) == 2 * len(first)
