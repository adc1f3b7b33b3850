"""Compensation generator C_ψ (paper Eqs. 15–16) and the posture deviation it reads.

Inputs per 200 Hz tick: the projected body-frame load F̂_body (6, in B about B's origin), the
posture deviation Δη = [roll − roll_ref, pitch − pitch_ref, ω_imu (3)] and the nominal base command
u_nom (3); gating cues: the gripper stroke and the contact descriptor [s, Δs]. Output: the bounded
residual r = r_max ⊙ tanh(g · r̄), with r̄ = MLP(F̂_body, Δη, u_nom) and g = σ(gate(gripper, s, Δs)) a
learned gate, so that only task-relevant loads produce corrections. Trained with an L1 loss on
r* = u_exec − u_nom from the operator's demonstrations.

`PostureReference`: η_ref follows the IMU roll/pitch with a 2 s exponential average while the
descriptor says "no contact" (s below `contact_strength_nm`), and is frozen during contact, so a sustained
push shows as a deviation instead of being absorbed into the reference.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from fwbc.compensation.shaper import RESIDUAL_LIMIT
from fwbc.control.wbc import roll_pitch_from_quat_wxyz
from fwbc.data.checkpoint import config_from, load_state_strict, read_checkpoint, save_checkpoint
from fwbc.robot.interface import CONTROL_DT_S

IN_DIM = 6 + 5 + 3
GATE_DIM = 3


@dataclass(frozen=True)
class GeneratorConfig:
    hidden: int = 64
    r_max: tuple[float, float, float] = RESIDUAL_LIMIT
    steps: int = 3000
    batch: int = 512
    lr: float = 2e-3
    seed: int = 0
    ref_tau_s: float = 2.0
    contact_strength_nm: float = 1.0  # descriptor strength (N·m) above which the posture reference freezes


class PostureReference:
    def __init__(self, cfg: GeneratorConfig | None = None):
        self.cfg = cfg or GeneratorConfig()
        self.reset()

    def reset(self) -> None:
        self.ref: np.ndarray | None = None

    def step(self, quat_wxyz: np.ndarray, gyro: np.ndarray, s_contact: float, dt: float = CONTROL_DT_S) -> np.ndarray:
        rp = np.array(roll_pitch_from_quat_wxyz(quat_wxyz))
        if self.ref is None:
            self.ref = rp.copy()
        elif math.isfinite(s_contact) and s_contact < self.cfg.contact_strength_nm:
            self.ref += (dt / (self.cfg.ref_tau_s + dt)) * (rp - self.ref)
        return np.concatenate([rp - self.ref, np.asarray(gyro, dtype=np.float64)])


class GeneratorNet(nn.Module):
    def __init__(self, cfg: GeneratorConfig):
        super().__init__()
        self.cfg = cfg
        self.mlp = nn.Sequential(
            nn.Linear(IN_DIM, cfg.hidden),
            nn.Tanh(),
            nn.Linear(cfg.hidden, cfg.hidden),
            nn.Tanh(),
            nn.Linear(cfg.hidden, 3),
        )
        self.gate = nn.Linear(GATE_DIM, 1)
        self.register_buffer("x_mean", torch.zeros(IN_DIM))
        self.register_buffer("x_std", torch.ones(IN_DIM))
        self.register_buffer("g_mean", torch.zeros(GATE_DIM))
        self.register_buffer("g_std", torch.ones(GATE_DIM))
        self.register_buffer("r_max", torch.tensor(cfg.r_max))

    def forward(self, x: torch.Tensor, cues: torch.Tensor) -> torch.Tensor:
        g = torch.sigmoid(self.gate((cues - self.g_mean) / self.g_std))
        return self.r_max * torch.tanh(g * self.mlp((x - self.x_mean) / self.x_std))


def generator_inputs(
    wrench_body: np.ndarray, posture_dev: np.ndarray, u_nom: np.ndarray, gripper_q: np.ndarray, descriptor: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    x = np.concatenate([np.atleast_2d(wrench_body), np.atleast_2d(posture_dev), np.atleast_2d(u_nom)], axis=-1)
    cues = np.concatenate([np.atleast_2d(np.asarray(gripper_q).reshape(-1, 1)), np.atleast_2d(descriptor)], axis=-1)
    return x.astype(np.float32), cues.astype(np.float32)


class Generator:
    name = "compensation_generator"

    def __init__(self, net: GeneratorNet):
        self.net = net.eval()
        # the 200 Hz path evaluates the small MLP in NumPy (a PyTorch call costs ~50 µs of overhead)
        sd = {k: v.detach().double().numpy() for k, v in net.state_dict().items()}
        self._layers = [(sd[f"mlp.{i}.weight"], sd[f"mlp.{i}.bias"]) for i in (0, 2, 4)]
        self._gate = (sd["gate.weight"][0], float(sd["gate.bias"][0]))
        self._norm = (sd["x_mean"], sd["x_std"], sd["g_mean"], sd["g_std"], sd["r_max"])

    def __call__(self, x: np.ndarray, cues: np.ndarray) -> np.ndarray:
        """Bounded residual(s) r, (…, 3); inputs must be finite (the shaper gates invalid ones)."""
        if np.ndim(x) == 1:
            xm, xs, gm, gs, r_max = self._norm
            h = (np.asarray(x, dtype=np.float64) - xm) / xs
            for i, (w, b) in enumerate(self._layers):
                h = w @ h + b
                if i < 2:
                    h = np.tanh(h)
            z = float(self._gate[0] @ ((np.asarray(cues, dtype=np.float64) - gm) / gs)) + self._gate[1]
            g = 0.5 * (1.0 + math.tanh(0.5 * z))  # the logistic function, overflow-free
            return r_max * np.tanh(g * h)
        with torch.no_grad():
            out = self.net(
                torch.from_numpy(np.atleast_2d(x).astype(np.float32)),
                torch.from_numpy(np.atleast_2d(cues).astype(np.float32)),
            )
        return out.numpy().astype(np.float64)

    # ---- checkpoints (fwbc.data.checkpoint): config.json + model.safetensors
    def save(self, path: str | os.PathLike) -> Path:
        return save_checkpoint(path, self.name, asdict(self.net.cfg), self.net.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Generator:
        ck = read_checkpoint(path, cls.name)
        net = GeneratorNet(config_from(GeneratorConfig, ck.config, ck.folder))
        load_state_strict(net, ck.tensors, ck.folder)
        return cls(net)


def train_generator(
    x: np.ndarray, cues: np.ndarray, target: np.ndarray, cfg: GeneratorConfig | None = None, progress: bool = True
) -> Generator:
    from tqdm import tqdm

    cfg = cfg or GeneratorConfig()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    net = GeneratorNet(cfg)
    net.x_mean.copy_(torch.from_numpy(x.mean(0)))
    net.x_std.copy_(torch.from_numpy(x.std(0) + 1e-3))
    net.g_mean.copy_(torch.from_numpy(cues.mean(0)))
    net.g_std.copy_(torch.from_numpy(cues.std(0) + 1e-3))
    xt, ct, yt = (torch.from_numpy(a.astype(np.float32)) for a in (x, cues, target))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    scale = torch.tensor(cfg.r_max)
    for _ in tqdm(range(cfg.steps), desc="generator", disable=not progress, mininterval=2.0):
        i = torch.from_numpy(rng.integers(0, len(x), cfg.batch))
        loss = ((net(xt[i], ct[i]) - yt[i]).abs() / scale).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return Generator(net)
