"""HSR-Force: history–state residual force estimation (paper §Sensorless Interaction Estimation).

Two small LSTM experts run at 200 Hz and predict the free-motion torque τ̂_free of the six arm
joints: the history expert from the torque-and-motion history, the state expert from motion and
posture only (features.py). A fixed gate on the state residual r = τ_meas − τ̂_free,state blends them:
α = G_fixed(‖r‖_σ) = smoothstep((‖r‖_σ − z_lo) / (z_hi − z_lo)), τ̂_free = (1 − α) τ̂_hist + α τ̂_state,
with ‖r‖_σ = ‖r ⊘ σ(‖q̇‖)‖ the residual in units of the state expert's own free-motion spread:
σ_j(v) = max(a_j + b_j v, σ_floor) per joint, the 68th-percentile line of |r_j| against the joint
speed v = ‖q̇‖ (linear quantile regression, slope ≥ 0). All of it is free-motion statistics of
held-back recordings no expert is trained on (excitation and touch, `pipeline.gate_paths`): a_j, b_j
as said, z_lo = the 95th percentile of ‖r‖_σ there, z_hi = 1.6 z_lo.
(The plain ‖r‖ of the paper weighs a joint by its torque range and one threshold serves every
speed; but the state expert is ≈ 2.5× more accurate at rest than in fast motion and its error is
largest on the yaw joint, which most contacts barely load — docs/estimation.md has the measurements.)

Sign: `tau_ext` is returned in the ground-truth convention (the torque the environment exerts on
the joints, `gt_tau_ext`): tau_ext = τ̂_free − τ_meas. The paper's raw residual τ_meas − τ̂_free is
its negative (the motor pushing back); the descriptor s = ‖·‖ is the same for both.

The experts are stateful LSTMs over the episode (reset at its start). They are trained on random
chunks with a burn-in (the first `burn_in_ticks` of a chunk only warm the state), with the loss on
free-motion frames only. Streaming (`step`) runs one LSTM cell step per tick in NumPy (~tens of µs);
the batch form (`run`) runs PyTorch's LSTM over the whole episode; a test proves they agree.
"""

from __future__ import annotations

import collections
import copy
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from fwbc.data.checkpoint import CheckpointError, config_from, load_state_strict, read_checkpoint, save_checkpoint
from fwbc.estimation.features import (
    HIST_DIM,
    STATE_DIM,
    STATE_DQ_COLS,
    accel_step,
    features_from_sample,
    features_from_stream,
    free_motion_mask,
)
from fwbc.estimation.output import EstimatorOutput
from fwbc.robot.interface import ProprioSample


@dataclass(frozen=True)
class HSRForceConfig:
    hidden: int = 64
    chunk_ticks: int = 250
    burn_in_ticks: int = 50
    batch: int = 16
    steps: int = 3000
    lr: float = 5e-3
    seed: int = 0
    gate_quantile: float = 0.95  # z_lo: this quantile of the normalised free-motion residual
    gate_hi_factor: float = 1.6  # z_hi = factor · z_lo
    gate_scale_quantile: float = 0.68  # σ_j(v): this quantile line of |r_j| against ‖q̇‖
    hist_delay_ticks: int = 1  # the history expert reads τ_meas this many ticks late
    # the experts' loss skips this many ticks after a labelled contact (and 10 before it, free_motion_mask):
    # few enough that it learns the step-like retract right after a release, enough to cover 1–2 ticks of
    # sensing latency (0 learned contact away under `hard`; docs/estimation.md, "Round 2")
    train_mask_after_ticks: int = 3
    hist_dim: int = HIST_DIM
    state_dim: int = STATE_DIM


class Expert(nn.Module):
    def __init__(self, in_dim: int, hidden: int):
        super().__init__()
        self.lstm = nn.LSTM(in_dim, hidden, batch_first=True)
        self.head = nn.Linear(hidden, 6)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.lstm(x)[0])


class HSRForceNet(nn.Module):
    """Both experts with their normalisation (buffers, saved in the checkpoint) and gate thresholds."""

    def __init__(self, cfg: HSRForceConfig):
        super().__init__()
        self.cfg = cfg
        self.hist = Expert(cfg.hist_dim, cfg.hidden)
        self.state = Expert(cfg.state_dim, cfg.hidden)
        for name, dim in (("hist", cfg.hist_dim), ("state", cfg.state_dim), ("tau", 6)):
            self.register_buffer(f"{name}_mean", torch.zeros(dim))
            self.register_buffer(f"{name}_std", torch.ones(dim))
        self.register_buffer("gate_z_lo_hi", torch.tensor([1.0, 2.5]))  # z_lo, z_hi (dimensionless)
        # σ_j(v) = a_j + b_j ‖q̇‖ (N·m, N·m·s/rad), one row per joint
        self.register_buffer("gate_scale", torch.tensor([[1.0, 0.0]] * 6))

    def forward(self, hist: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T, ·) features → (τ̂_free,hist, τ̂_free,state), each (B, T, 6) in N·m."""
        th = self.hist((hist - self.hist_mean) / self.hist_std) * self.tau_std + self.tau_mean
        ts = self.state((state - self.state_mean) / self.state_std) * self.tau_std + self.tau_mean
        return th, ts


SIGMA_FLOOR_NM = 0.02  # the current sensor's noise floor (sim MotorEffects.tau_noise_floor_nm)


def gate(z: np.ndarray | float, z_lo: float, z_hi: float) -> np.ndarray:
    """G_fixed: smoothstep from 0 at z_lo to 1 at z_hi."""
    x = np.clip((np.asarray(z, dtype=np.float64) - z_lo) / max(z_hi - z_lo, 1e-9), 0.0, 1.0)
    return x * x * (3 - 2 * x)


def normalised_residual(r: np.ndarray, speed: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """‖r ⊘ σ(v)‖ for residuals r (…, 6) at joint speeds v = ‖q̇‖ (…); scale (6, 2) = [a_j, b_j]."""
    sigma = np.maximum(scale[:, 0] + scale[:, 1] * np.asarray(speed)[..., None], SIGMA_FLOOR_NM)
    return np.linalg.norm(r / sigma, axis=-1)


def combine(
    tau_meas: np.ndarray,
    t_hist: np.ndarray,
    t_state: np.ndarray,
    dq: np.ndarray,
    scale: np.ndarray,
    z_lo: float,
    z_hi: float,
    mode: str = "gate",
) -> tuple[np.ndarray, np.ndarray]:
    """(tau_ext (…, 6) in the gt convention, alpha (…)) for mode gate / history / state."""
    if mode == "gate":
        alpha = gate(normalised_residual(tau_meas - t_state, np.linalg.norm(dq, axis=-1), scale), z_lo, z_hi)
    elif mode == "history":
        alpha = np.zeros(tau_meas.shape[:-1])
    elif mode == "state":
        alpha = np.ones(tau_meas.shape[:-1])
    else:
        raise ValueError(f"unknown mode {mode!r}")
    t_free = (1 - alpha)[..., None] * t_hist + alpha[..., None] * t_state
    return t_free - tau_meas, alpha


class _LSTMCellNp:
    """One PyTorch-LSTM step in NumPy (gate order i, f, g, o), for the 200 Hz loop."""

    def __init__(self, lstm: nn.LSTM, head: nn.Linear):
        self.w_ih = lstm.weight_ih_l0.detach().double().numpy()
        self.w_hh = lstm.weight_hh_l0.detach().double().numpy()
        self.b = (lstm.bias_ih_l0 + lstm.bias_hh_l0).detach().double().numpy()
        self.w_out = head.weight.detach().double().numpy()
        self.b_out = head.bias.detach().double().numpy()
        self.n = self.w_hh.shape[1]
        self.reset()

    def reset(self) -> None:
        self.h = np.zeros(self.n)
        self.c = np.zeros(self.n)

    def step(self, x: np.ndarray) -> np.ndarray:
        z = self.w_ih @ x + self.w_hh @ self.h + self.b
        n = self.n
        i, f = 1 / (1 + np.exp(-z[:n])), 1 / (1 + np.exp(-z[n : 2 * n]))
        g, o = np.tanh(z[2 * n : 3 * n]), 1 / (1 + np.exp(-z[3 * n :]))
        self.c = f * self.c + i * g
        self.h = o * np.tanh(self.c)
        return self.w_out @ self.h + self.b_out


class HSRForce:
    """The deployable estimator: `reset()`, `step(sample)` at 200 Hz, `run(stream)` for datasets."""

    name = "hsr_force"

    def __init__(self, net: HSRForceNet, mode: str = "gate"):
        self.net = net.eval()
        self.cfg = net.cfg
        self.mode = mode
        self.z_lo, self.z_hi = (float(v) for v in net.gate_z_lo_hi)  # thresholds on the normalised residual
        self.gate_scale = net.gate_scale.detach().double().numpy().copy()
        to_np = lambda t: t.detach().double().numpy()  # noqa: E731
        self._hm, self._hs = to_np(net.hist_mean), to_np(net.hist_std)
        self._sm, self._ss = to_np(net.state_mean), to_np(net.state_std)
        self._tm, self._ts = to_np(net.tau_mean), to_np(net.tau_std)
        self._cell_h = _LSTMCellNp(net.hist.lstm, net.hist.head)
        self._cell_s = _LSTMCellNp(net.state.lstm, net.state.head)
        self.reset()

    def reset(self) -> None:
        self._cell_h.reset()
        self._cell_s.reset()
        # the last `hist_delay_ticks` readings; until it is full its oldest entry is the first reading
        self._tau_past: collections.deque = collections.deque(maxlen=self.cfg.hist_delay_ticks)
        self._dq_prev: np.ndarray | None = None  # the acceleration filter's state (last valid tick)
        self._ddq_prev: np.ndarray | None = None

    def step(self, s: ProprioSample) -> EstimatorOutput:
        try:
            tau_meas = np.asarray(s.arm_tau_meas, dtype=np.float64)
            dq = np.asarray(s.arm_dq, dtype=np.float64)
            ddq = accel_step(dq, self._dq_prev, self._ddq_prev)
            xh, xs = features_from_sample(s, self._tau_past[0] if self._tau_past else tau_meas, ddq)
        except (ValueError, TypeError, RuntimeError, IndexError):  # wrong sizes reach numpy / Pinocchio
            xh = None
        # wrong sizes (a missing joint) or any NaN/inf: invalid, and the experts' state is untouched
        if (
            xh is None
            or xh.shape != (HIST_DIM,)
            or xs.shape != (STATE_DIM,)
            or tau_meas.shape != (6,)
            or not math.isfinite(float(xh @ xh) + float(xs @ xs) + float(tau_meas @ tau_meas))
        ):
            return EstimatorOutput(np.full(6, np.nan), float("nan"), False)
        t_hist = self._cell_h.step((xh - self._hm) / self._hs) * self._ts + self._tm
        t_state = self._cell_s.step((xs - self._sm) / self._ss) * self._ts + self._tm
        tau, alpha = self.combine(tau_meas, t_hist, t_state, dq, self.mode)
        self._tau_past.append(tau_meas)
        self._dq_prev, self._ddq_prev = dq, ddq
        return EstimatorOutput(tau, float(alpha), True)

    def combine(self, tau_meas, t_hist, t_state, dq, mode: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """This checkpoint's gate applied to expert outputs: (tau_ext, alpha)."""
        return combine(tau_meas, t_hist, t_state, dq, self.gate_scale, self.z_lo, self.z_hi, mode or self.mode)

    @torch.no_grad()
    def experts(self, st: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        hist, state = features_from_stream(st, self.cfg.hist_delay_ticks)
        th, ts = self.net(torch.from_numpy(hist)[None].double(), torch.from_numpy(state)[None].double())
        return th[0].numpy(), ts[0].numpy()

    def run(self, st: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Batch twin of stepping through one episode's stream: tau_ext (T, 6), alpha (T,), valid (T,).

        Rows with non-finite inputs are invalid (NaN outputs) and, as in `step`, do not advance the
        experts' state."""
        fields = ("arm_tau_meas", "arm_tau_cmd", "arm_q", "arm_dq", "imu_gyro", "imu_acc", "imu_quat_wxyz", "leg_q")
        valid = np.all(np.concatenate([np.isfinite(st[f]) for f in fields], axis=1), axis=1)
        sub = {k: v[valid] for k, v in st.items() if isinstance(v, np.ndarray) and len(v) == len(valid)}
        th, ts = self.experts(sub)
        tau = np.full((len(valid), 6), np.nan)
        alpha = np.full(len(valid), np.nan)
        tau[valid], alpha[valid] = self.combine(sub["arm_tau_meas"], th, ts, sub["arm_dq"])
        return {"tau_ext_hat": tau, "alpha": alpha, "valid": valid}

    # ---- checkpoints (fwbc.data.checkpoint): config.json + model.safetensors + normalization.json
    def save(self, path: str | os.PathLike) -> Path:
        sd = self.net.state_dict()
        norm = {k: sd[k].tolist() for k in sd if k.endswith(("_mean", "_std"))}  # for people; load reads the tensors
        norm["gate_z_lo_hi"] = [self.z_lo, self.z_hi]
        norm["gate_sigma_a_b"] = self.gate_scale.tolist()
        tensors = {k: v.float() for k, v in sd.items()}
        return save_checkpoint(path, self.name, asdict(self.cfg), tensors, {"normalization.json": norm})

    @classmethod
    def load(cls, path: str | os.PathLike, mode: str = "gate") -> HSRForce:
        ck = read_checkpoint(path, cls.name)
        cfg = config_from(HSRForceConfig, ck.config, ck.folder)
        if (cfg.hist_dim, cfg.state_dim) != (HIST_DIM, STATE_DIM):
            raise CheckpointError(
                f"{ck.folder}: checkpoint for features {cfg.hist_dim}/{cfg.state_dim}, "
                f"this version computes {HIST_DIM}/{STATE_DIM}"
            )
        net = HSRForceNet(cfg).double()
        load_state_strict(net, ck.tensors, ck.folder)
        return cls(net, mode)


# ---- training --------------------------------------------------------------------------------------
def load_episodes(
    stream_paths: list[Path], delay_ticks: int = 1, mask_after_ticks: int | None = None
) -> list[dict[str, np.ndarray]]:
    """Streams with their expert features; `mask` = the free-motion frames (`free_motion_mask`, as the
    gate and the metrics use them), `loss_mask` = the frames the experts' loss reads (`mask_after_ticks`
    after a contact instead of the default dilation)."""
    from fwbc.data.stream import read_stream

    eps = []
    for p in stream_paths:
        st = read_stream(p)
        hist, state = features_from_stream(st, delay_ticks)
        eps.append(
            {
                "hist": hist,
                "state": state,
                "tau": st["arm_tau_meas"].astype(np.float32),
                "mask": free_motion_mask(st),
                "loss_mask": free_motion_mask(st, dilate_after_ticks=mask_after_ticks),
                "stream": st,
            }
        )
    return eps


def train_hsr_force(
    train_streams: list[Path], val_streams: list[Path], cfg: HSRForceConfig | None = None, progress: bool = True
) -> HSRForce:
    cfg = cfg or HSRForceConfig()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    train = [
        e
        for e in load_episodes(train_streams, cfg.hist_delay_ticks, cfg.train_mask_after_ticks)
        if len(e["tau"]) >= cfg.chunk_ticks
    ]
    if not train:
        raise ValueError(f"no training episode is at least {cfg.chunk_ticks} ticks long")
    net = HSRForceNet(cfg)
    free = np.concatenate([e["loss_mask"] for e in train])
    for name, key in (("hist", "hist"), ("state", "state"), ("tau", "tau")):
        x = np.concatenate([e[key] for e in train])[free]
        getattr(net, f"{name}_mean").copy_(torch.from_numpy(x.mean(0)))
        getattr(net, f"{name}_std").copy_(torch.from_numpy(x.std(0) + 1e-3))
    opt = torch.optim.Adam([p for p in net.parameters()], lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.steps)
    weights = np.array([e["loss_mask"].sum() for e in train], float)
    weights /= weights.sum()
    bar = tqdm(range(cfg.steps), desc=f"HSR-Force seed {cfg.seed}", disable=not progress, mininterval=2.0)
    for _ in bar:
        hb, sb, tb, mb = [], [], [], []
        for i in rng.choice(len(train), cfg.batch, p=weights):
            e = train[i]
            # a quarter of the chunks start at the episode start, with the loss from the first tick,
            # so the experts also work from a cold (zero) state right after `reset()`
            cold = rng.uniform() < 0.25
            t0 = 0 if cold else int(rng.integers(0, len(e["tau"]) - cfg.chunk_ticks + 1))
            sl = slice(t0, t0 + cfg.chunk_ticks)
            hb.append(e["hist"][sl])
            sb.append(e["state"][sl])
            tb.append(e["tau"][sl])
            m = e["loss_mask"][sl].copy()
            if not cold:
                m[: cfg.burn_in_ticks] = False
            mb.append(m)
        hist, state, tau = (torch.from_numpy(np.stack(x)) for x in (hb, sb, tb))
        mask = torch.from_numpy(np.stack(mb)).float()[..., None]
        th, ts = net(hist, state)
        z = lambda t: (t - net.tau_mean) / net.tau_std  # noqa: E731
        loss = (((z(th) - z(tau)) ** 2 + (z(ts) - z(tau)) ** 2) * mask).sum() / mask.sum().clamp_min(1) / 6
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        sched.step()
        bar.set_postfix(loss=f"{loss.item():.4f}")
    est = HSRForce(net.double())
    fit_gate(est, load_episodes(val_streams, cfg.hist_delay_ticks) if val_streams else train, cfg)
    return est


def fit_gate(est: HSRForce, episodes: list[dict], cfg: HSRForceConfig) -> None:
    """G_fixed from the free-motion frames of `episodes` (held-back recordings no expert trained on):
    σ_j(v) = the `gate_scale_quantile` line of |r_j| against v = ‖q̇‖ (linear quantile regression),
    z_lo = the `gate_quantile` of ‖r ⊘ σ(v)‖, z_hi = `gate_hi_factor` · z_lo."""
    from scipy.optimize import minimize

    r, v = [], []
    for e in episodes:
        _, ts = est.experts(e["stream"])
        r.append((e["tau"] - ts)[e["mask"]])
        v.append(np.linalg.norm(e["stream"]["arm_dq"], axis=1)[e["mask"]])
    r, v = np.concatenate(r), np.concatenate(v)
    q = cfg.gate_scale_quantile
    scale = np.zeros((6, 2))
    for j in range(6):
        y = np.abs(r[:, j])

        def pinball(p, y=y):
            e = y - p[0] - p[1] * v
            return float(np.mean(np.maximum(q * e, (q - 1) * e)))

        # two parameters: Nelder–Mead on the (convex, piecewise-linear) pinball loss is enough. The
        # spread may not shrink with speed (a negative slope would reach the floor in fast motion
        # and open the gate there): a fit with b < 0 is replaced by the constant quantile.
        a, b = minimize(pinball, [np.quantile(y, q), 0.0], method="Nelder-Mead", options={"xatol": 1e-5}).x
        scale[j] = (a, b) if b >= 0 else (np.quantile(y, q), 0.0)
    z_lo = float(np.quantile(normalised_residual(r, v, scale), cfg.gate_quantile))
    est.gate_scale = scale
    est.net.gate_scale.copy_(torch.from_numpy(scale).to(est.net.gate_scale.dtype))
    est.net.gate_z_lo_hi.copy_(torch.tensor([z_lo, cfg.gate_hi_factor * z_lo], dtype=est.net.gate_z_lo_hi.dtype))
    est.z_lo, est.z_hi = z_lo, cfg.gate_hi_factor * z_lo


# ---- deployable export ---------------------------------------------------------------------------
class HSRForceStepModule(nn.Module):
    """One 200 Hz step as a TorchScript-able module: (features, τ_meas, LSTM states) → (τ_ext, α, states)."""

    def __init__(self, est: HSRForce):
        super().__init__()
        net = copy.deepcopy(est.net).float()
        self.hist_cell, self.state_cell = (
            nn.LSTMCell(net.cfg.hist_dim, net.cfg.hidden),
            nn.LSTMCell(net.cfg.state_dim, net.cfg.hidden),
        )
        for cell, expert in ((self.hist_cell, net.hist), (self.state_cell, net.state)):
            cell.weight_ih.data.copy_(expert.lstm.weight_ih_l0.data)
            cell.weight_hh.data.copy_(expert.lstm.weight_hh_l0.data)
            cell.bias_ih.data.copy_(expert.lstm.bias_ih_l0.data)
            cell.bias_hh.data.copy_(expert.lstm.bias_hh_l0.data)
        self.hist_head, self.state_head = net.hist.head, net.state.head
        for k in ("hist_mean", "hist_std", "state_mean", "state_std", "tau_mean", "tau_std"):
            self.register_buffer(k, getattr(net, k).clone())
        self.register_buffer("gate_scale", torch.from_numpy(est.gate_scale).float())
        self.z_lo, self.z_hi = float(est.z_lo), float(est.z_hi)
        self.sigma_floor = SIGMA_FLOOR_NM
        self.dq_lo, self.dq_hi = STATE_DQ_COLS

    def forward(
        self,
        hist_x: torch.Tensor,
        state_x: torch.Tensor,
        tau_meas: torch.Tensor,
        hh: torch.Tensor,
        ch: torch.Tensor,
        hs: torch.Tensor,
        cs: torch.Tensor,
    ):
        hh, ch = self.hist_cell((hist_x - self.hist_mean) / self.hist_std, (hh, ch))
        hs, cs = self.state_cell((state_x - self.state_mean) / self.state_std, (hs, cs))
        t_hist = self.hist_head(hh) * self.tau_std + self.tau_mean
        t_state = self.state_head(hs) * self.tau_std + self.tau_mean
        speed = torch.linalg.vector_norm(state_x[..., self.dq_lo : self.dq_hi], dim=-1, keepdim=True)  # ‖q̇‖
        sigma = torch.clamp(self.gate_scale[:, 0] + self.gate_scale[:, 1] * speed, min=self.sigma_floor)
        r_norm = torch.linalg.vector_norm((tau_meas - t_state) / sigma, dim=-1)
        x = torch.clamp((r_norm - self.z_lo) / (self.z_hi - self.z_lo), 0.0, 1.0)
        alpha = x * x * (3 - 2 * x)
        t_free = (1 - alpha)[..., None] * t_hist + alpha[..., None] * t_state
        return t_free - tau_meas, alpha, hh, ch, hs, cs


def export_torchscript(est: HSRForce, path: str | os.PathLike) -> Path:
    mod = torch.jit.script(HSRForceStepModule(est))
    out = Path(path)
    mod.save(str(out))
    return out
