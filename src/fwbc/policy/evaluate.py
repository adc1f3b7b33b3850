"""`fwbc policy eval-offline`: held-out flow-matching loss and action error of pi05_force checkpoints.

On the held-out episodes (the last `heldout_fraction` by episode index, as in training), every
`stride`-th frame is evaluated with fixed noise and flow-matching times (seeded), so the numbers of
different checkpoints are comparable:
- `fm_loss`: π0.5's flow-matching loss (normalised action space, padded steps included, as trained);
- action error: the predicted chunk (10 Euler steps, unnormalised) against the recorded chunk, mean
  absolute error per action group — arm joint targets (rad), gripper target (m of finger stroke), nominal base
  command (vx, vy in m/s, ωz in rad/s) — over the chunk's real (not padded) steps.
Frames are split into contact and free by the ground-truth descriptor at the frame: contact when the
newest valid sample has s ≥ `contact_s_nm` (1 N·m, ~3× the estimators' free-motion residual R90).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from fwbc.policy.data import heldout_dataset
from fwbc.policy.train import ACTION_GROUPS, load_policy

CONTACT_S_NM = 1.0
PRESS_S_NM = 2.0  # a frame presses (the wiping press benchmarks): newest ground-truth s at least this


def newest_descriptor_s(batch: dict) -> torch.Tensor:
    """The newest valid ground-truth contact descriptor s (N·m) of each frame of a batch, (B,);
    −inf where the history holds no valid sample yet."""
    v, m = batch["observation.interaction_gt"], batch["observation.interaction_gt_mask"].bool()
    newest = torch.where(m, torch.arange(m.shape[1]).expand_as(m), -1).max(dim=1).values  # (B,)
    s = v[torch.arange(len(v)), newest.clamp_min(0), 0]
    return torch.where(newest >= 0, s, torch.full_like(s, -torch.inf))


def presses(item: dict) -> bool:
    """Does one dataset frame press (its newest ground-truth s ≥ PRESS_S_NM)?"""
    keys = ("observation.interaction_gt", "observation.interaction_gt_mask")
    return bool(newest_descriptor_s({k: item[k][None] for k in keys})[0] >= PRESS_S_NM)


def _contact(batch: dict) -> torch.Tensor:
    return newest_descriptor_s(batch) >= CONTACT_S_NM


@torch.no_grad()
def eval_offline(
    checkpoint: str | os.PathLike,
    data: str | os.PathLike,
    heldout_fraction: float = 0.2,
    stride: int = 3,
    batch_size: int = 32,
    seed: int = 0,
    progress: bool = True,
    estimator: str | os.PathLike | None = None,
) -> dict:
    policy, pre, post = load_policy(checkpoint)
    cfg = policy.config
    ds = heldout_dataset(data, cfg, heldout_fraction, estimator=estimator, progress=progress)
    idx = list(range(0, len(ds), stride))
    loader = torch.utils.data.DataLoader(torch.utils.data.Subset(ds, idx), batch_size=batch_size, shuffle=False)
    gen = torch.Generator().manual_seed(seed)
    # flow-matching times from their own seeded stream too (torch's Beta sampler has no generator
    # argument, and the global RNG's state depends on what ran before in the process)
    time_rng = np.random.default_rng(seed)
    groups = cfg.action_groups or ACTION_GROUPS
    sums = {split: {g: 0.0 for g in groups} for split in ("contact", "free", "all")}
    counts = {split: {g: 0 for g in groups} for split in sums}
    frames = {"contact": 0, "free": 0}
    fm_losses, fm_n = [], 0
    policy.eval()
    for raw in tqdm(loader, desc=f"eval {cfg.force_source}", unit="batch", disable=not progress):
        target = raw["action"].float()  # (B, H, D), unnormalised
        pad = raw["action_is_pad"].bool()
        contact = _contact(raw)
        batch = pre(dict(raw))
        b = target.shape[0]
        # fixed noise and time per batch (same for every checkpoint)
        noise = torch.randn(b, cfg.chunk_size, cfg.max_action_dim, generator=gen)
        time = torch.from_numpy(time_rng.beta(cfg.time_sampling_beta_alpha, cfg.time_sampling_beta_beta, b)).float()
        time = time * cfg.time_sampling_scale + cfg.time_sampling_offset
        policy._set_force_context(batch)
        images, img_masks = policy._preprocess_images(batch)
        actions = policy.prepare_action(batch)
        losses = policy.model.forward(
            images,
            img_masks,
            batch["observation.language.tokens"],
            batch["observation.language.attention_mask"],
            actions,
            noise,
            time,
        )[:, :, : target.shape[-1]]
        fm_losses.append(float(losses.mean()) * b)
        fm_n += b
        pred = policy.model.sample_actions(
            images,
            img_masks,
            batch["observation.language.tokens"],
            batch["observation.language.attention_mask"],
            noise=noise.clone(),
        )[:, :, : target.shape[-1]]
        policy.fusion.set_force_context(None)
        pred = post(pred)  # unnormalise (and absolute actions if enabled), on the CPU
        err = (pred.float() - target).abs()  # (B, H, D)
        real = ~pad
        for split, sel in (("contact", contact), ("free", ~contact), ("all", torch.ones_like(contact))):
            m = real & sel[:, None]
            for g, dims in groups.items():
                e = err[..., dims].mean(-1)
                sums[split][g] += float(e[m].sum())
                counts[split][g] += int(m.sum())
        frames["contact"] += int(contact.sum())
        frames["free"] += int((~contact).sum())
    mae = {
        split: {g: (sums[split][g] / counts[split][g] if counts[split][g] else float("nan")) for g in groups}
        for split in sums
    }
    return {
        "checkpoint": str(checkpoint),
        "force_source": cfg.force_source,
        "heldout_episodes": ds.episodes,
        "frames": frames,
        "fm_loss": sum(fm_losses) / fm_n if fm_n else float("nan"),
        "action_mae": mae,
    }


def run_name(checkpoint: str | os.PathLike) -> str:
    """A checkpoint's run: RUN for RUN, RUN/last and RUN/last/pretrained_model."""
    p = Path(checkpoint)
    while p.name in ("last", "pretrained_model") and p.parent != p:
        p = p.parent
    return p.name


def table_markdown(results: list[dict]) -> str:
    head = "| checkpoint | force | FM loss | arm (rad) free / contact | gripper free / contact | base free / contact |"
    lines = [head, "|---|---|---|---|---|---|"]
    for r in results:
        m = r["action_mae"]
        cells = [f"{m['free'][g]:.4f} / {m['contact'][g]:.4f}" for g in ("arm", "gripper", "base")]
        lines.append(
            f"| {run_name(r['checkpoint'])} | {r['force_source']} | {r['fm_loss']:.4f} | " + " | ".join(cells) + " |"
        )
    f = results[0]["frames"] if results else {}
    lines.append(f"\n(held-out frames: {f.get('free', 0)} free, {f.get('contact', 0)} contact)")
    return "\n".join(lines)


def discover_runs(path: str | os.PathLike) -> list[Path]:
    """Checkpoints under a folder of runs (e.g. OUT/{none,estimated,gt}/last, or the shipped
    checkpoints' folder), or the folder itself."""
    p = Path(path)
    if (p / "last").exists() or (p / "model.safetensors").exists() or (p / "pretrained_model").exists():
        return [p]
    runs = (
        sorted(d for d in p.iterdir() if d.is_dir() and ((d / "last").exists() or (d / "model.safetensors").exists()))
        if p.exists()
        else []
    )
    if not runs:
        raise FileNotFoundError(f"{p}: no pi05_force checkpoints")
    return runs


__all__ = ["eval_offline", "table_markdown", "discover_runs"]
