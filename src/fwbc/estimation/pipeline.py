"""Train every estimator on the same data and seeds, and evaluate them into the paper's Table 1.

A data folder holds `fwbc collect` outputs, one per recording kind (any folder names): each
episode's kind comes from its task — excite, calib, touch, door (door and door_no_closer). The last
`heldout` episodes of each kind (by episode index) are held out; the rest train. Protocol
(docs/estimation.md): those held-out episodes are the *validation* split, for design decisions; the
final table of a profile comes once from a separate `test_dir` of fresh seeds (`evaluate(test_dir=…)`).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.data.collect import list_episodes
from fwbc.data.split import SPLITS, heldout_split
from fwbc.data.stream import read_stream
from fwbc.estimation.features import free_motion_mask
from fwbc.estimation.gmo_si import GMOSI, identify
from fwbc.estimation.hsr_force import HSRForce, HSRForceConfig, train_hsr_force
from fwbc.estimation.learned_baselines import DFMLP, DFMLPConfig, Next, NextConfig, train_dfmlp, train_next
from fwbc.estimation.metrics import ForceAdapter, aggregate, bootstrap_intervals, episode_metrics, summarise_seeds
from fwbc.estimation.replay import GT_SENSOR_LABEL, gt_sensor_run

KIND_OF_TASK = {"excite": "excite", "calib": "calib", "touch": "touch", "door": "door", "door_no_closer": "door"}


def find_episodes(data_dir: str | Path) -> dict[str, list[tuple[Path, dict]]]:
    root = Path(data_dir)
    found: dict[str, list[tuple[Path, dict]]] = {k: [] for k in ("excite", "calib", "touch", "door")}
    for path, row in list_episodes(root, subfolders=True):
        kind = KIND_OF_TASK.get(row["task"])
        if kind:
            found[kind].append((path, row))
    if not any(found.values()):
        raise ValueError(f"{root}: no excite/calib/touch/door episodes (collect them with `fwbc collect`)")
    return found


def split(found: dict, heldout: int) -> tuple[dict, dict]:
    """Per recording kind, the `estimator` split (`fwbc.data.split`) with `heldout` episodes."""
    rule = dataclasses.replace(SPLITS["estimator"], count=heldout)
    train, test = {}, {}
    for kind, eps in found.items():
        tr, te = heldout_split(len(eps), rule)
        train[kind], test[kind] = [eps[i] for i in tr], [eps[i] for i in te]
    return train, test


def training_split(data_dir, heldout: int = 25, extra_train: list[str | Path] | None = None) -> dict:
    """`split`'s training half of `data_dir`, with every episode of the `extra_train` folders added."""
    train, _ = split(find_episodes(data_dir), heldout)
    for extra in extra_train or []:
        for kind, eps in find_episodes(extra).items():
            train[kind] = eps + train[kind]
    return train


def gate_paths(train: dict) -> list[Path]:
    """The held-back recordings (never trained on) whose free-motion frames set HSR-Force's gate: the
    last sixth of the training excitation and touch recordings — smooth excitation and the step-like
    reach / retract motions around touches (door "free" frames are not used: the door still pushes
    the body while it is crossed)."""
    out = []
    for kind in ("excite", "touch"):
        eps = [p for p, _ in train[kind]]
        out += eps[-max(1, len(eps) // 6) :] if len(eps) > 1 else []
    return out or [p for k in ("excite", "touch", "door") for p, _ in train[k]][-1:]


def hsr_force_paths(train: dict) -> tuple[list[Path], list[Path]]:
    """(fit, gate) recordings of HSR-Force for a training split: the experts fit on the free-motion
    recordings minus the held-back `gate_paths`, which set the gate."""
    free_paths = [p for k in ("excite", "touch", "door") for p, _ in train[k]]
    gate = gate_paths(train)
    return [p for p in free_paths if p not in gate] or free_paths, gate


def train_all(
    data_dir,
    out_dir,
    seeds=(0, 1, 2),
    heldout: int = 25,
    steps_scale: float = 1.0,
    extra_train: list[str | Path] | None = None,
    progress: bool = True,
    mask_after_ticks: int | None = None,
) -> Path:
    """Every estimator on the training split of `data_dir`; `extra_train` folders join the training
    split whole (the held-out episodes, and so the table, stay those of `data_dir`). `mask_after_ticks`:
    HSR-Force's training mask after a labelled contact (default `HSRForceConfig.train_mask_after_ticks`)."""
    train = training_split(data_dir, heldout, extra_train)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    free_paths = [p for k in ("excite", "touch", "door") for p, _ in train[k]]
    fit_paths, val_paths = hsr_force_paths(train)
    free_streams = [read_stream(p) for p in free_paths]
    calib_streams = [read_stream(p) for p, _ in train["calib"]]
    excite_streams = [read_stream(p) for p, _ in train["excite"]] or free_streams  # each file read once
    gmo = GMOSI(identify(excite_streams, [free_motion_mask(s) for s in excite_streams]))
    gmo.save(out / "gmo_si")
    for seed in seeds:
        mask = HSRForceConfig.train_mask_after_ticks if mask_after_ticks is None else mask_after_ticks
        hsteps = max(10, int(HSRForceConfig.steps * steps_scale))
        hcfg = HSRForceConfig(seed=seed, steps=hsteps, train_mask_after_ticks=mask)
        train_hsr_force(fit_paths, val_paths, hcfg, progress=progress).save(out / "hsr_force" / f"seed{seed}")
        ncfg = NextConfig(seed=seed, steps=max(10, int(NextConfig.steps * steps_scale)))
        train_next(free_streams, ncfg, progress=progress).save(out / "next" / f"seed{seed}")
        if calib_streams:
            dcfg = DFMLPConfig(seed=seed, steps=max(10, int(DFMLPConfig.steps * steps_scale)))
            train_dfmlp(free_streams, calib_streams, dcfg, progress=progress).save(out / "df_mlp" / f"seed{seed}")
    (out / "split.json").write_text(json.dumps({k: [str(p) for p, _ in v] for k, v in train.items()}, indent=2))
    return out


def evaluate(
    data_dir,
    ck_dir,
    heldout: int = 25,
    payload_kg: list[float] | None = None,
    known_load_dir: str | Path | None = None,
    progress: bool = True,
    test_dir: str | Path | None = None,
    bootstrap: int = 200,
) -> dict:
    """The table on the held-out (validation) episodes of `data_dir`, or on every episode of
    `test_dir` (fresh seeds). `known_load_dir`: every calibration recording there (e.g. payload
    masses no estimator was trained with) replaces the evaluated calibration episodes in the
    known-load columns. `bootstrap`: resamples of the episodes (within each kind) for the 95 %
    intervals of every column (0: none)."""
    if test_dir is not None:
        test = find_episodes(test_dir)
    else:
        _, test = split(find_episodes(data_dir), heldout)
    if known_load_dir is not None:
        test["calib"] = find_episodes(known_load_dir)["calib"]
        if not test["calib"]:
            raise ValueError(f"{known_load_dir}: no calibration recordings (`fwbc collect --task calib`)")
    if payload_kg:
        test["calib"] = [
            (p, r) for p, r in test["calib"] if np.isclose(read_stream(p)["payload_kg"].max(), payload_kg).any()
        ]
    ck = Path(ck_dir)
    seeds = sorted(int(p.name[4:]) for p in (ck / "hsr_force").glob("seed*"))
    hsr = {s: HSRForce.load(ck / "hsr_force" / f"seed{s}") for s in seeds}
    nxt = {s: Next.load(ck / "next" / f"seed{s}") for s in seeds if (ck / "next" / f"seed{s}").exists()}
    dfm = {s: DFMLP.load(ck / "df_mlp" / f"seed{s}") for s in seeds if (ck / "df_mlp" / f"seed{s}").exists()}
    gmo = GMOSI.load(ck / "gmo_si") if (ck / "gmo_si").exists() else None
    adapter = ForceAdapter()
    per: dict[str, dict[int, list]] = {}

    def add(method, seed, kind, st, tau, force):
        per.setdefault(method, {}).setdefault(seed, []).append(episode_metrics(kind, st, tau, force))

    episodes = [(k, p) for k, eps in test.items() for p, _ in eps]
    for kind, path in tqdm(episodes, desc="evaluate", unit="episode", disable=not progress):
        st = read_stream(path)
        q = st["arm_q"]
        for s, est in hsr.items():
            th, ts = est.experts(st)
            for mode, label in (
                ("state", "HSR-Force (state only)"),
                ("history", "HSR-Force (history only)"),
                ("gate", "HSR-Force (dual + gate)"),
            ):
                tau, _ = est.combine(st["arm_tau_meas"], th, ts, st["arm_dq"], mode)
                add(label, s, kind, st, tau, adapter.force_n(q, tau))
        for s, est in nxt.items():
            tau = est.run(st)["tau_ext_hat"]
            add("NEXT", s, kind, st, tau, adapter.force_n(q, tau))
        for s, est in dfm.items():
            add("DF-MLP", s, kind, st, None, est.run(st)["force_hat_n"])
        if gmo is not None:
            tau = gmo.run(st)["tau_ext_hat"]
            add("GMO-SI", 0, kind, st, tau, adapter.force_n(q, tau))
        if "oracle_tau_free_meas" in st:
            tau = gt_sensor_run(st)["tau_ext_hat"]
            add(GT_SENSOR_LABEL, 0, kind, st, tau, adapter.force_n(q, tau))
    order = [
        "GMO-SI",
        "NEXT",
        "DF-MLP",
        "HSR-Force (state only)",
        "HSR-Force (history only)",
        "HSR-Force (dual + gate)",
        GT_SENSOR_LABEL,
    ]
    table, intervals = {}, {}
    kinds = [k for k, _ in episodes]
    for m in order:
        if m in per:
            results = [aggregate(v, has_tau=(m != "DF-MLP")) for v in per[m].values()]
            table[m] = summarise_seeds(results)
            if bootstrap:
                intervals[m] = bootstrap_intervals(list(per[m].values()), kinds, m != "DF-MLP", bootstrap)
    return {
        "table": table,
        "intervals_95": intervals,
        "bootstrap_resamples": bootstrap,
        "split": "test" if test_dir is not None else "validation",
        "seeds": seeds,
        "heldout": {k: len(v) for k, v in test.items()},
        "door_episode": str(test["door"][0][0]) if test["door"] else None,
    }
