"""Learned baselines, trained on the same data and seeds as HSR-Force.

NEXT (FACTR 2): an LSTM (2 layers × 128, MLP head) over a history of [q, q̇, q_cmd − q] predicting the
free-space torque at the last step (MSE), normalisation fitted on training data only. The public
recipe uses a 1 s window at 50 Hz; at 200 Hz we keep the same 1 s span and 50 steps by taking every
4th sample back from the current one (the current sample always included), so each 200 Hz estimate
sees exactly what the 50 Hz model saw. τ̂_ext = τ̂_free − τ_meas (gt convention).

DF-MLP (Shan & Pham 2024): an MLP with two 1024-unit hidden layers from the current joint state and
currents [q, q̇, τ_meas, gravity in B] directly to a scalar force magnitude, trained with force
labels from the calibration recordings (the payload's m·g on calibration frames, 0 on free motion).
It has no joint-torque output (dashes in the torque columns of the table).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from fwbc.data.checkpoint import config_from, load_state_strict, read_checkpoint, save_checkpoint
from fwbc.estimation.features import free_motion_mask, gravity_dir_b

GRAVITY = 9.81


@dataclass(frozen=True)
class NextConfig:
    window: int = 50
    stride: int = 4
    hidden: int = 128
    layers: int = 2
    batch: int = 128
    steps: int = 600
    lr: float = 1e-3
    seed: int = 0


def next_inputs(st: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate([st["arm_q"], st["arm_dq"], st["arm_q_des"] - st["arm_q"]], axis=1).astype(np.float32)


def next_windows(x: np.ndarray, ends: np.ndarray, cfg: NextConfig) -> np.ndarray:
    """(len(ends), window, 18): samples ends − stride·(window−1) … ends, clamped at the episode start."""
    offs = np.arange(-(cfg.window - 1) * cfg.stride, 1, cfg.stride)
    idx = np.clip(ends[:, None] + offs[None, :], 0, len(x) - 1)
    return x[idx]


class NextNet(nn.Module):
    def __init__(self, cfg: NextConfig):
        super().__init__()
        self.cfg = cfg
        self.lstm = nn.LSTM(18, cfg.hidden, cfg.layers, batch_first=True)
        self.head = nn.Sequential(nn.Linear(cfg.hidden, 64), nn.ReLU(), nn.Linear(64, 6))
        for n, d in (("x", 18), ("y", 6)):
            self.register_buffer(f"{n}_mean", torch.zeros(d))
            self.register_buffer(f"{n}_std", torch.ones(d))

    def forward(self, w: torch.Tensor) -> torch.Tensor:
        h = self.lstm((w - self.x_mean) / self.x_std)[0][:, -1]
        return self.head(h) * self.y_std + self.y_mean


class Next:
    name = "next"

    def __init__(self, net: NextNet):
        self.net = net.eval()

    @torch.no_grad()
    def run(self, st: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        x = next_inputs(st)
        out = np.zeros((len(x), 6))
        for a in range(0, len(x), 2048):
            ends = np.arange(a, min(a + 2048, len(x)))
            out[ends] = self.net(torch.from_numpy(next_windows(x, ends, self.net.cfg))).numpy()
        valid = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(st["arm_tau_meas"]), axis=1)
        tau = np.where(valid[:, None], out - st["arm_tau_meas"], np.nan)
        return {"tau_ext_hat": tau, "alpha": np.zeros(len(x)), "valid": valid}

    def save(self, path) -> Path:
        return _save(self.net, self.name, self.net.cfg, path)

    @classmethod
    def load(cls, path) -> Next:
        return cls(_load(NextNet, NextConfig, cls.name, path))


def train_next(streams: list[dict], cfg: NextConfig | None = None, progress: bool = True) -> Next:
    cfg = cfg or NextConfig()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    xs = [next_inputs(st) for st in streams]
    ys = [st["arm_tau_meas"].astype(np.float32) for st in streams]
    ends = [np.flatnonzero(free_motion_mask(st)) for st in streams]
    net = NextNet(cfg)
    allx = np.concatenate([x[e] for x, e in zip(xs, ends, strict=True)])
    ally = np.concatenate([y[e] for y, e in zip(ys, ends, strict=True)])
    net.x_mean.copy_(torch.from_numpy(allx.mean(0)))
    net.x_std.copy_(torch.from_numpy(allx.std(0) + 1e-3))
    net.y_mean.copy_(torch.from_numpy(ally.mean(0)))
    net.y_std.copy_(torch.from_numpy(ally.std(0) + 1e-3))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sizes = np.array([len(e) for e in ends], float)
    for _ in tqdm(range(cfg.steps), desc=f"NEXT seed {cfg.seed}", disable=not progress, mininterval=2.0):
        eps = rng.choice(len(xs), cfg.batch, p=sizes / sizes.sum())
        w, y = [], []
        for i in eps:
            k = int(rng.choice(ends[i]))
            w.append(next_windows(xs[i], np.array([k]), cfg)[0])
            y.append(ys[i][k])
        pred = net(torch.from_numpy(np.stack(w)))
        loss = (((pred - torch.from_numpy(np.stack(y))) / net.y_std) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return Next(net)


@dataclass(frozen=True)
class DFMLPConfig:
    hidden: int = 1024
    batch: int = 256
    steps: int = 800
    lr: float = 1e-3
    seed: int = 0


def dfmlp_inputs(st: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate(
        [st["arm_q"], st["arm_dq"], st["arm_tau_meas"], gravity_dir_b(st["imu_quat_wxyz"])], axis=1
    ).astype(np.float32)


class DFMLPNet(nn.Module):
    def __init__(self, cfg: DFMLPConfig):
        super().__init__()
        self.cfg = cfg
        self.mlp = nn.Sequential(
            nn.Linear(21, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, 1)
        )
        self.register_buffer("x_mean", torch.zeros(21))
        self.register_buffer("x_std", torch.ones(21))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp((x - self.x_mean) / self.x_std)[..., 0]


class DFMLP:
    name = "df_mlp"

    def __init__(self, net: DFMLPNet):
        self.net = net.eval()

    @torch.no_grad()
    def run(self, st: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        x = dfmlp_inputs(st)
        valid = np.all(np.isfinite(x), axis=1)
        f = self.net(torch.from_numpy(np.nan_to_num(x))).numpy().astype(float)
        return {"force_hat_n": np.where(valid, np.abs(f), np.nan), "valid": valid}

    def save(self, path) -> Path:
        return _save(self.net, self.name, self.net.cfg, path)

    @classmethod
    def load(cls, path) -> DFMLP:
        return cls(_load(DFMLPNet, DFMLPConfig, cls.name, path))


def train_dfmlp(
    free_streams: list[dict], calib_streams: list[dict], cfg: DFMLPConfig | None = None, progress: bool = True
) -> DFMLP:
    cfg = cfg or DFMLPConfig()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    xs, ys = [], []
    for st in free_streams:
        m = free_motion_mask(st)
        xs.append(dfmlp_inputs(st)[m])
        ys.append(np.zeros(m.sum(), np.float32))
    for st in calib_streams:
        m = np.asarray(st["payload_kg"]) > 0
        xs.append(dfmlp_inputs(st)[m])
        ys.append((np.asarray(st["payload_kg"])[m] * GRAVITY).astype(np.float32))
    x, y = np.concatenate(xs), np.concatenate(ys)
    net = DFMLPNet(cfg)
    net.x_mean.copy_(torch.from_numpy(x.mean(0)))
    net.x_std.copy_(torch.from_numpy(x.std(0) + 1e-3))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    for _ in tqdm(range(cfg.steps), desc=f"DF-MLP seed {cfg.seed}", disable=not progress, mininterval=2.0):
        i = torch.from_numpy(rng.integers(0, len(x), cfg.batch))
        loss = ((net(xt[i]) - yt[i]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return DFMLP(net)


def _save(net: nn.Module, name: str, cfg, path) -> Path:
    return save_checkpoint(path, name, asdict(cfg), net.state_dict())


def _load(net_cls, cfg_cls, name: str, path: str | os.PathLike):
    ck = read_checkpoint(path, name)
    net = net_cls(config_from(cfg_cls, ck.config, ck.folder))
    load_state_strict(net, ck.tensors, ck.folder)
    return net
