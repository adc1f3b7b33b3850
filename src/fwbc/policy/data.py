"""Training/evaluation data for `pi05_force` from a `fwbc collect` folder.

Frames come from the folder's LeRobotDataset v3 (`DIR/lerobot`, LeRobot's reader, action chunks via
`delta_timestamps`, `action_is_pad` past an episode's end). Each frame carries two force histories:
- `observation.interaction_gt` (+ `_mask`): the ground-truth descriptor history stored at collection;
- `observation.interaction_est` (+ `_mask`): an estimator's history rebuilt causally here — the
  estimator (the shipped HSR-Force by default) is run over the episode's 200 Hz stream, its τ̂_ext
  summarised as [s, Δs], and `histories_at(frame time)` takes the K samples at or before the frame
  (the same batch twin of the runtime buffer). Computed once per folder and estimator and cached in
  `DIR/interaction_est/<estimator>.npz`.
Each frame also carries the memory features `observation.gripper_held`, `observation.gripper_held_age` and `…_age60`
(`fwbc.data.collect.GripperHeldLatch` over the episode's frames up to it, the loop's own latch), read by
policies trained with `--memory`.
Episodes are split by episode index: the last `heldout_fraction` are held out.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from fwbc.data.checkpoint import shipped
from fwbc.data.collect import CAMERAS, MEMORY_KEYS, STATE_NAMES, load_frames, memory_sequences, read_manifest
from fwbc.data.split import SPLITS, heldout_split
from fwbc.data.stream import atomic_savez, read_stream
from fwbc.interaction.buffer import histories_at
from fwbc.interaction.descriptor import contact_descriptor_batch
from fwbc.robot.interface import POLICY_HZ

EST_KEY, EST_MASK = "observation.interaction_est", "observation.interaction_est_mask"


class PolicyDataError(ValueError):
    """A dataset folder cannot be used for policy training (missing export, bad files)."""


def _estimator_tag(ck: Path) -> str:
    h = hashlib.sha1((ck / "model.safetensors").read_bytes()).hexdigest()[:10]
    return f"hsr_force_{h}"


def episode_histories(estimator, st: dict, frame_t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The estimator's descriptor history at each frame time: (values (F, K, 2), mask (F, K)).
    Causal: the estimator runs forward in time and each history holds samples at or before its frame."""
    d, ok = contact_descriptor_batch(estimator.run(st)["tau_ext_hat"])
    d = np.where(ok[:, None], d, np.nan)
    values, mask, _ = histories_at(st["t_s"], d, frame_t_s)
    return values.astype(np.float32), mask


def estimated_histories(data_dir: str | os.PathLike, estimator: str | os.PathLike | None = None, progress=True):
    """{fwbc episode index: (values (F, K, 2) float32, mask (F, K) bool)} for every finished episode."""
    from fwbc.estimation.hsr_force import HSRForce

    root = Path(data_dir)
    ck = Path(estimator) if estimator else shipped("hsr_force")
    cache = root / "interaction_est" / f"{_estimator_tag(ck)}.npz"
    rows = read_manifest(root)
    if not rows:
        raise PolicyDataError(f"{root}: no finished episodes (manifest.jsonl)")
    if cache.exists():
        try:
            with np.load(cache) as z:
                out = {int(k[2:]): (z[k], z["m_" + k[2:]]) for k in z.files if k.startswith("v_")}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:  # truncated: recompute it
            warnings.warn(f"{cache}: unreadable cache ({err}); recomputing it", stacklevel=2)
            out = {}
        if set(out) >= {r["episode"] for r in rows}:
            return out
    est = HSRForce.load(ck)
    out = {}
    for r in tqdm(rows, desc="estimated force histories", unit="episode", disable=not progress):
        st = read_stream(root / r["stream"])
        fr = load_frames(root / r["frames"])
        out[r["episode"]] = episode_histories(est, st, np.asarray(fr["t_s"], np.float64))
    cache.parent.mkdir(exist_ok=True)
    # two trainings started together on one folder both fill it (the same content): atomic_savez's
    # per-writer temporary file keeps one's rename from taking the other's file away
    v = {f"v_{e}": v for e, (v, _) in out.items()}
    atomic_savez(cache, compressed=False, **v, **{f"m_{e}": m for e, (_, m) in out.items()})
    return out


def _rows_by_lerobot_episode(root: Path) -> list[dict]:
    """Manifest rows indexed by LeRobot episode: the k-th finished episode in episode order (the export's)."""
    return sorted(read_manifest(root), key=lambda r: r["episode"])


def _load_episodes(root: Path, episodes: list[int] | None, progress: bool):
    """([frames of each selected episode], first item index of each): LeRobot episode k is the k-th
    finished episode in episode order (the export's order)."""
    rows = _rows_by_lerobot_episode(root)
    chosen = range(len(rows)) if episodes is None else sorted(episodes)
    eps = []
    for k in tqdm(chosen, desc="frames into memory", unit="episode", disable=not progress):
        fr = load_frames(root / rows[k]["frames"])
        fr["episode"], fr["cameras"] = rows[k]["episode"], [c for c in CAMERAS if c in fr]
        eps.append(fr)
    starts = np.cumsum([0] + [len(f["action"]) for f in eps])[:-1]
    return eps, starts


def episodes_of_tasks(data_dir: str | os.PathLike, episodes: list[int], tasks: tuple[str, ...]) -> list[int]:
    """The LeRobot episode indices among `episodes` whose task is one of `tasks` (all if empty): a
    policy trained on one task of a mixed folder (`fwbc policy train --tasks door`)."""
    if not tasks:
        return list(episodes)
    rows = _rows_by_lerobot_episode(Path(data_dir))
    return [k for k in episodes if rows[k]["task"] in tasks]


def memory_by_episode(hf_dataset) -> dict[int, dict[str, np.ndarray]]:
    """fwbc episode → memory feature → its value on each of the episode's frames (by frame index)."""
    hf = hf_dataset.with_format("numpy", columns=["fwbc_episode", "frame_index", "observation.state"])
    ep = np.asarray(hf["fwbc_episode"]).reshape(-1)
    j = np.asarray(hf["frame_index"]).reshape(-1)
    state = np.asarray(hf["observation.state"])
    q = state[:, STATE_NAMES.index("gripper_q")]
    nom = state[:, [STATE_NAMES.index(f"base_nom_prev_{c}") for c in ("vx", "vy", "wz")]]
    out = {}
    for e in np.unique(ep):
        sel = np.flatnonzero(ep == e)
        sel = sel[np.argsort(j[sel])]
        if not np.array_equal(j[sel], np.arange(len(sel))):
            raise PolicyDataError(f"episode {int(e)}: frame indices are not 0…{len(sel) - 1}")
        out[int(e)] = memory_sequences(q[sel], nom[sel])
    return out


def split_episodes(n_episodes: int, heldout_fraction: float = 0.2) -> tuple[list[int], list[int]]:
    """(train, held-out) LeRobot episode indices: the `policy` split (`fwbc.data.split`), the last
    fraction (at least one) held out."""
    if n_episodes < 2:
        raise PolicyDataError(f"need at least 2 episodes to hold one out, found {n_episodes}")
    return heldout_split(n_episodes, dataclasses.replace(SPLITS["policy"], fraction=heldout_fraction))


def heldout_dataset(data, cfg, heldout_fraction: float = 0.2, **kw) -> PolicyDataset:
    """The held-out episodes of DATA as a checkpoint with config `cfg` reads them (its chunk size,
    its force history); `kw` go to PolicyDataset (in_memory, estimator, progress)."""
    kw.setdefault("progress", False)
    probe = PolicyDataset(data, 1, progress=kw["progress"], with_estimated=False)
    _, held = split_episodes(probe.meta.total_episodes, heldout_fraction)
    with_est = cfg.force_source == "estimated"
    return PolicyDataset(data, cfg.chunk_size, episodes=held, with_estimated=with_est, **kw)


NORMALISED_KEYS = ("observation.state", "action")  # images are not normalised (pi0.5: IDENTITY)


def train_stats(
    meta, hf_dataset, train_episodes: list[int], more: list[tuple] = (), relative_mask=(), chunk_size: int = 1
) -> dict:
    """Normalisation statistics of the normalised features over the *training* episodes only
    (LeRobot's export computes them over every episode, held-out ones included), of this dataset and
    of any `more` (hf_dataset, training episodes) pairs. Other keys keep LeRobot's statistics of
    the first dataset (they are not used for normalisation).

    With relative actions (`relative_mask`: True for the action dims taken relative to the state
    dim of the same index), those dims' statistics are of what the model is trained on: action[t + k] − state[t]
    for every chunk offset k < `chunk_size` (the chunk's padded tail repeats the last action, as the
    dataset serves it), as openpi computes its delta-action statistics."""
    from lerobot.datasets.compute_stats import get_feature_stats

    cols: dict[str, list[np.ndarray]] = {k: [] for k in NORMALISED_KEYS}
    rel = np.flatnonzero(np.asarray(relative_mask, bool))
    deltas: list[np.ndarray] = []
    for hf, eps in [(hf_dataset, train_episodes), *more]:
        # LeRobot's torch transform formats whole rows (it decodes every image to read one column):
        # the plain numpy view reads the columns alone, ≈ 10× faster
        hf = hf.with_format("numpy", columns=["episode_index", *NORMALISED_KEYS])
        ep = np.asarray(hf["episode_index"]).reshape(-1)
        sel = np.isin(ep, np.asarray(eps))
        if not sel.any():
            raise PolicyDataError(f"no frames in training episodes {eps[:5]}…")
        for key in NORMALISED_KEYS:
            cols[key].append(np.asarray(hf[key], np.float64)[sel])
        if len(rel):
            a, s, e = cols["action"][-1][:, rel], cols["observation.state"][-1][:, rel], ep[sel]
            for k in np.unique(e):  # frames of an episode are contiguous and in order
                i = np.flatnonzero(e == k)
                ahead = np.minimum(i[:, None] + np.arange(chunk_size), i[-1])  # (n, H) frame indices
                deltas.append((a[ahead] - s[i][:, None, :]).reshape(-1, len(rel)))
    stats = {k: dict(v) for k, v in meta.stats.items()}
    for key in NORMALISED_KEYS:
        stats[key] = get_feature_stats(np.concatenate(cols[key]), axis=0, keepdims=False)
    if len(rel):
        d = get_feature_stats(np.concatenate(deltas), axis=0, keepdims=False)
        for name, v in stats["action"].items():
            if name != "count":
                v = np.array(v, np.float64)
                v[rel] = d[name]
                stats["action"][name] = v
    return stats


class PolicyDataset(torch.utils.data.Dataset):
    """LeRobot frames with action chunks and both force histories (the estimated one unless
    `with_estimated=False`, for runs that do not use it).

    `in_memory=True` serves the same items from the episodes' frame files held in memory (uint8
    images): LeRobot's reader decodes three PNGs and queries the action chunk per item, ≈ 3× the
    compute of a tiny training step on one core (benchmarks/policy_data_speed.py). The items are equal
    to LeRobot's in every key the policy reads (tests/policy/test_data.py)."""

    def __init__(
        self,
        data_dir: str | os.PathLike,
        chunk_size: int,
        episodes: list[int] | None = None,
        estimator: str | os.PathLike | None = None,
        fps: int = POLICY_HZ,
        progress: bool = True,
        with_estimated: bool = True,
        in_memory: bool = False,
    ):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        root = Path(data_dir)
        if not (root / "lerobot" / "meta" / "info.json").exists():
            raise PolicyDataError(f"{root}: no LeRobot export (collect without --no-lerobot)")
        self.lerobot = LeRobotDataset(
            "fwbc/wlarm_sim",
            root=root / "lerobot",
            episodes=episodes,
            delta_timestamps={"action": [i / fps for i in range(chunk_size)]},
        )
        self.est = estimated_histories(root, estimator, progress=progress) if with_estimated else None
        self.chunk_size = int(chunk_size)
        self.episodes = episodes  # LeRobot episode indices served (None: all)
        self.memory = _load_episodes(root, episodes, progress) if in_memory else None
        self.memory_features = memory_by_episode(self.lerobot.hf_dataset)

    @property
    def meta(self):
        return self.lerobot.meta

    def __len__(self) -> int:
        return len(self.lerobot)

    def _memory_item(self, i: int) -> dict:
        eps, starts = self.memory
        k = int(np.searchsorted(starts, i, side="right") - 1)
        fr, j = eps[k], i - int(starts[k])
        n = len(fr["action"])
        steps = np.arange(j, j + self.chunk_size)
        item = {
            "observation.state": torch.from_numpy(fr["state"][j]),
            "action": torch.from_numpy(fr["action"][np.minimum(steps, n - 1)]),
            "action_is_pad": torch.from_numpy(steps >= n),
            "observation.interaction_gt": torch.from_numpy(fr["interaction_gt"][j]),
            "observation.interaction_gt_mask": torch.from_numpy(fr["interaction_gt_mask"][j]),
            "fwbc_episode": torch.tensor([fr["episode"]]),
            "frame_index": torch.tensor(j),
            "task": str(fr["task_text"]),
        }
        for cam in fr["cameras"]:
            item[f"observation.images.{cam}"] = torch.from_numpy(fr[cam][j]).permute(2, 0, 1).float() / 255.0
        return item

    def __getitem__(self, i: int) -> dict:
        item = self._memory_item(i) if self.memory is not None else self.lerobot[i]
        ep, j = int(item["fwbc_episode"].reshape(-1)[0]), int(item["frame_index"])
        for name, key in MEMORY_KEYS.items():
            item[key] = torch.tensor([self.memory_features[ep][name][j]])
        if self.est is None:
            return item
        if ep not in self.est:
            raise PolicyDataError(f"frame {i}: episode {ep} has no estimated history")
        v, m = self.est[ep]
        item[EST_KEY] = torch.from_numpy(v[j])
        item[EST_MASK] = torch.from_numpy(m[j])
        return item
