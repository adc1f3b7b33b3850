"""Train and evaluate the compensation generator from demonstrations (u_nom, u_exec pairs).

The body load fed to the generator during training is what it will see at run time: HSR-Force's
estimate replayed over each recorded stream (or the ground truth with `load="gt"`). Offline metric:
L1 of r against r* = u_exec − u_nom on held-out episodes, beside a zero-residual baseline and a
linear least-squares model on the same inputs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fwbc.compensation.chain import chain_inputs_batch
from fwbc.compensation.generator import GeneratorConfig, train_generator
from fwbc.data.collect import list_episodes
from fwbc.data.split import SPLITS, heldout_split
from fwbc.data.stream import read_stream


def episode_rows(st: dict, estimator, load: str = "estimated") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tau = st["gt_tau_ext"] if load == "gt" else estimator.run(st)["tau_ext_hat"]
    x, cues, ok = chain_inputs_batch(st, tau)
    target = st["base_cmd_exec"] - st["base_cmd_nom"]
    return x[ok], cues[ok], target[ok]


def streams_in(dirs: list[str | Path]) -> list[Path]:
    out = [path for d in dirs for path, _ in list_episodes(d)]
    if not out:
        raise ValueError(f"no episodes in {dirs}")
    return out


def train_and_eval(
    dirs: list[str | Path],
    estimator,
    out: str | Path,
    load: str = "estimated",
    heldout_frac: float = 0.25,
    cfg: GeneratorConfig | None = None,
    progress: bool = True,
) -> dict:
    paths = streams_in(dirs)
    if len(paths) < 2:
        raise ValueError(f"{dirs}: need at least 2 episodes to hold one out, found {len(paths)}")
    _, held = heldout_split(len(paths), dataclasses.replace(SPLITS["compensation"], fraction=heldout_frac))
    test = set(held)
    rows = {"train": [], "test": []}
    for i, p in enumerate(paths):
        rows["test" if i in test else "train"].append(episode_rows(read_stream(p), estimator, load))
    x, c, y = (np.concatenate([r[k] for r in rows["train"]]) for k in range(3))
    gen = train_generator(x, c, y, cfg, progress=progress)
    gen.save(out)
    xt, ct, yt = (np.concatenate([r[k] for r in rows["test"]]) for k in range(3))
    lin, *_ = np.linalg.lstsq(np.hstack([x, np.ones((len(x), 1))]), y, rcond=None)
    pred_lin = np.hstack([xt, np.ones((len(xt), 1))]) @ lin
    loaded = np.abs(yt).sum(axis=1) > 1e-6
    res = {}
    for name, pred in (("generator", gen(xt, ct)), ("linear", pred_lin), ("zero", np.zeros_like(yt))):
        res[name] = {
            "l1_all": float(np.abs(pred - yt).mean()),
            "l1_loaded": float(np.abs(pred[loaded] - yt[loaded]).mean()) if loaded.any() else float("nan"),
        }
    res["test_frames"], res["loaded_frames"] = int(len(yt)), int(loaded.sum())
    res["train_episodes"], res["test_episodes"] = len(rows["train"]), len(rows["test"])
    return res
