"""The shipped tiny pi05_force checkpoints load strictly and act on real collected frames."""

import pytest
import torch

from fwbc.data.checkpoint import shipped
from fwbc.policy.data import PolicyDataset
from fwbc.policy.train import load_policy


@pytest.mark.parametrize("source", ["none", "estimated", "gt"])
def test_shipped_tiny_policy_predicts_a_chunk(source, policy_dataset):
    policy, pre, post = load_policy(f"tiny_{source}")
    assert (shipped(f"tiny_{source}") / "model.safetensors").stat().st_size < 8 * 2**20
    cfg = policy.config
    assert cfg.force_source == source and cfg.size_preset == "tiny"
    if source != "none":
        assert policy.fusion.alpha_f.item() != 0.0  # the fusion was trained open
    ds = PolicyDataset(policy_dataset, cfg.chunk_size, episodes=[0], progress=False)
    items = [ds[i] for i in (10, 90)]
    batch = {k: torch.stack([it[k] for it in items]) for k in items[0] if isinstance(items[0][k], torch.Tensor)}
    batch["task"] = [it["task"] for it in items]
    torch.manual_seed(0)
    chunk = post(policy.predict_action_chunk(pre(batch)))
    assert chunk.shape == (2, cfg.chunk_size, 16) and torch.isfinite(chunk).all()
    arm = chunk[..., :6]
    assert (arm.abs() < 3.5).all()  # joint targets in radians, not normalised values
