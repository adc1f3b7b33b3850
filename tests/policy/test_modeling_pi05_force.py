"""pi05_force on π0.5's real code path at the tiny size: training, inference, fusion, strict loading."""

import copy

import pytest
import torch
from conftest import model_batch, tiny_features
from torch import nn

from fwbc.policy.configuration_pi05_force import PI05ForceConfig, tiny_config
from fwbc.policy.modeling_pi05_force import (
    CheckpointMismatchError,
    PI05ForcePolicy,
    PI05ForcePytorch,
    is_force_key,
    key_problems,
)


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    return PI05ForcePolicy(tiny_features(tiny_config(force_source="estimated")))


def _chunk(policy, batch, seed=1):
    torch.manual_seed(seed)  # the same initial noise for both calls
    return policy.predict_action_chunk(batch)


def test_forward_backward_and_chunk(policy):
    cfg = policy.config
    batch = model_batch(cfg)
    policy.train()
    policy.fusion.alpha_f.data.fill_(0.5)
    loss, info = policy.forward(batch)
    assert loss.ndim == 0 and torch.isfinite(loss)
    policy.zero_grad()
    loss.backward()
    fusion_grads = [p.grad for n, p in policy.fusion.named_parameters() if n.startswith(("encoder", "cross_attn"))]
    assert all(g is not None and torch.isfinite(g).all() for g in fusion_grads)
    assert any(g.abs().sum() > 0 for g in fusion_grads)  # the force path is trained by the FM loss
    assert policy.model.action_in_proj.weight.grad.abs().sum() > 0
    chunk = _chunk(policy, batch)
    assert chunk.shape == (3, cfg.chunk_size, 16) and torch.isfinite(chunk).all()
    policy.fusion.alpha_f.data.fill_(0.0)


def test_closed_gate_equals_plain_pi05(policy):
    """α_f = 0 (the initial state), or no valid sample: exactly π0.5's output with the same weights."""
    batch = model_batch(policy.config)
    plain = copy.deepcopy(policy)
    fused = plain.model.action_out_proj
    linear = nn.Linear(fused.in_features, fused.out_features)
    linear.load_state_dict({"weight": fused.weight.detach(), "bias": fused.bias.detach()})
    plain.model.action_out_proj = linear
    torch.manual_seed(1)
    ref = super(PI05ForcePolicy, plain).predict_action_chunk(batch)  # lerobot's PI05Policy method
    assert policy.fusion.alpha_f.item() == 0.0
    assert torch.equal(_chunk(policy, batch), ref)
    policy.fusion.alpha_f.data.fill_(1.0)
    no_valid = dict(batch, **{"observation.interaction_est_mask": torch.zeros(3, 13, dtype=torch.bool)})
    assert torch.equal(_chunk(policy, no_valid), ref)
    assert not torch.allclose(_chunk(policy, batch), ref)  # open gate: the force path acts
    policy.fusion.alpha_f.data.fill_(0.0)


def test_force_history_changes_actions_when_open(policy):
    policy.fusion.alpha_f.data.fill_(2.0)
    a = model_batch(policy.config)
    b = dict(a, **{"observation.interaction_est": a["observation.interaction_est"] * 4 + 10})
    assert (_chunk(policy, a) - _chunk(policy, b)).abs().max() > 1e-4
    policy.fusion.alpha_f.data.fill_(0.0)


def test_force_source_none_and_gt_keys():
    torch.manual_seed(0)
    none = PI05ForcePolicy(tiny_features(tiny_config(force_source="none")))
    batch = model_batch(none.config)
    for k in [k for k in batch if "interaction" in k]:
        del batch[k]
    assert torch.isfinite(_chunk(none, batch)).all()  # no force keys needed
    gt = PI05ForcePolicy(tiny_features(tiny_config(force_source="gt")))
    with pytest.raises(KeyError, match="interaction_gt"):
        gt.predict_action_chunk(batch)


def test_bad_force_input_is_refused(policy):
    batch = model_batch(policy.config)
    wrong = dict(batch, **{"observation.interaction_est": torch.zeros(3, 12, 2)})
    with pytest.raises(ValueError, match="must be"):
        policy.predict_action_chunk(wrong)
    nan = batch["observation.interaction_est"].clone()
    nan[0, -1, 0] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        policy.predict_action_chunk(dict(batch, **{"observation.interaction_est": nan}))
    masked = batch["observation.interaction_est_mask"].clone()
    masked[0, -1] = False  # a NaN in a masked sample is ignored
    out = policy.predict_action_chunk(
        dict(batch, **{"observation.interaction_est": nan, "observation.interaction_est_mask": masked})
    )
    assert torch.isfinite(out).all()


def test_interaction_keys_are_not_state_features():
    cfg = tiny_features(tiny_config())
    from lerobot.configs import FeatureType, PolicyFeature

    cfg.input_features["observation.interaction_gt"] = PolicyFeature(FeatureType.STATE, (13, 2))
    cfg.validate_features()
    assert not any(k.startswith("observation.interaction") for k in cfg.input_features)
    with pytest.raises(ValueError, match="force_source"):
        PI05ForceConfig(force_source="sensor")


def test_strict_loading_round_trip_and_pi05_checkpoint(policy, tmp_path):
    policy.fusion.alpha_f.data.fill_(0.3)
    policy.save_pretrained(tmp_path / "ck")
    back = PI05ForcePolicy.from_pretrained(tmp_path / "ck", local_files_only=True)
    batch = model_batch(policy.config)
    assert torch.equal(_chunk(back, batch), _chunk(policy, batch))
    policy.fusion.alpha_f.data.fill_(0.0)

    from safetensors.torch import load_file, save_file

    state = load_file(str(tmp_path / "ck" / "model.safetensors"))
    pi05 = {k: v for k, v in state.items() if not is_force_key(k)}  # a plain π0.5 checkpoint
    save_file(pi05, str(tmp_path / "ck" / "model.safetensors"))
    from_pi05 = PI05ForcePolicy.from_pretrained(tmp_path / "ck", local_files_only=True)
    assert from_pi05.fusion.alpha_f.item() == 0.0  # new force modules at their initial (closed) state
    assert torch.equal(from_pi05.model.action_out_proj.weight, policy.model.action_out_proj.weight)

    broken = dict(pi05)
    del broken[next(k for k in broken if "gemma_expert" in k)]
    save_file(broken, str(tmp_path / "ck" / "model.safetensors"))
    with pytest.raises(CheckpointMismatchError, match="missing"):
        PI05ForcePolicy.from_pretrained(tmp_path / "ck", local_files_only=True)
    save_file({**pi05, "model.extra.weight": torch.zeros(2)}, str(tmp_path / "ck" / "model.safetensors"))
    with pytest.raises(CheckpointMismatchError, match="unexpected"):
        PI05ForcePolicy.from_pretrained(tmp_path / "ck", local_files_only=True)
    partial = {k: v for k, v in state.items() if "alpha_f" not in k}  # a pi05_force checkpoint missing one key
    save_file(partial, str(tmp_path / "ck" / "model.safetensors"))
    with pytest.raises(CheckpointMismatchError, match="missing"):
        PI05ForcePolicy.from_pretrained(tmp_path / "ck", local_files_only=True)
    (tmp_path / "ck" / "model.safetensors").unlink()
    with pytest.raises(CheckpointMismatchError, match="cannot read"):
        PI05ForcePolicy.from_pretrained(tmp_path / "ck", local_files_only=True)


def test_real_size_pi05_base_keys_load_with_only_force_modules_missing():
    """On the meta device (no memory): pi05_force at gemma_2b + gemma_300m has exactly π0.5's keys
    plus the force modules, so lerobot/pi05_base passes the strict check and nothing else does."""
    from lerobot.policies.pi05.configuration_pi05 import PI05Config
    from lerobot.policies.pi05.modeling_pi05 import PI05Pytorch

    with torch.device("meta"):
        ours = {f"model.{k}" for k in PI05ForcePytorch(PI05ForceConfig(device="cpu")).state_dict()}
        base = {f"model.{k}" for k in PI05Pytorch(PI05Config(device="cpu")).state_dict()}
    assert base <= ours and ours - base and all(is_force_key(k) for k in ours - base)
    assert key_problems(sorted(ours - base), [], checkpoint_has_force=False) == []
    assert key_problems(sorted(ours - base), [], checkpoint_has_force=True)
    assert key_problems([], ["model.x"], checkpoint_has_force=False)


def test_a_pi05_config_is_upgraded_with_force_defaults():
    from lerobot.policies.pi05.configuration_pi05 import PI05Config

    from fwbc.policy.modeling_pi05_force import upgrade_config

    base = PI05Config(device="cpu", chunk_size=20, n_action_steps=10)
    up = upgrade_config(base, force_source="gt")
    assert isinstance(up, PI05ForceConfig) and up.type == "pi05_force"
    assert (up.chunk_size, up.n_action_steps, up.paligemma_variant) == (20, 10, "gemma_2b")
    assert up.force_source == "gt" and up.force_k == 13 and up.size_preset == "pi05"
