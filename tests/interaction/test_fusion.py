import pytest
import torch
from torch import nn

from fwbc.interaction.fusion import ForceFusedOutProj, ForceTokenConfig, ForceTokenEncoder

CFG = ForceTokenConfig(width=32, gru_hidden=16, n_tokens=3, n_heads=4)


def make(seed=0):
    torch.manual_seed(seed)
    base = nn.Linear(32, 7)
    return base, ForceFusedOutProj.from_linear(base, CFG)


def history(b=2, valid=True):
    v = torch.randn(b, 13, 2) * torch.tensor([5.0, 0.5])
    m = torch.ones(b, 13, dtype=torch.bool) if valid else torch.zeros(b, 13, dtype=torch.bool)
    return v, m


def test_state_dict_keys_of_a_linear_load_unchanged():
    base, fused = make()
    fresh = ForceFusedOutProj(32, 7, CFG)
    missing, unexpected = fresh.load_state_dict(base.state_dict(), strict=False)
    assert unexpected == []
    assert all(k.startswith(("encoder.", "cross_attn.", "gate.", "alpha_f")) for k in missing)
    assert torch.equal(fresh.weight, base.weight) and torch.equal(fresh.bias, base.bias)


def test_identical_to_plain_linear_at_init_and_without_context():
    base, fused = make()
    z = torch.randn(2, 50, 32)
    assert torch.equal(fused(z), base(z))  # no context
    v, m = history()
    with fused.force_context(v, m):
        assert torch.equal(fused(z), base(z))  # α_f = 0 at init
    with torch.no_grad():
        fused.alpha_f.fill_(0.7)
    v0, m0 = history(valid=False)
    with fused.force_context(v0, m0):
        assert torch.equal(fused(z), base(z))  # no valid sample: the gate is closed
    with fused.force_context(v, m):
        assert not torch.allclose(fused(z), base(z))  # open gate: force changes the output


def test_gradients_reach_alpha_then_encoder_and_gate():
    _, fused = make()
    z = torch.randn(2, 10, 32)
    v, m = history()
    fused.set_force_context(v, m)
    fused(z).square().sum().backward()
    assert fused.alpha_f.grad is not None and fused.alpha_f.grad.abs() > 0  # only α_f at exactly α_f = 0
    opt = torch.optim.SGD(fused.parameters(), lr=1e-2)
    opt.step()
    opt.zero_grad()
    fused(z).square().sum().backward()  # after one step α_f ≠ 0: everything gets gradient
    for name in (
        "encoder.gru.weight_ih_l0",
        "encoder.to_tokens.weight",
        "encoder.norm.weight",
        "gate.weight",
        "cross_attn.in_proj_weight",
    ):
        assert dict(fused.named_parameters())[name].grad.abs().sum() > 0, name


def test_encoder_shapes_normalisation_and_errors():
    enc = ForceTokenEncoder(CFG)
    v, m = history(5)
    assert enc(v, m).shape == (5, 3, 32)
    enc.fit_normalisation(v, m)
    assert torch.allclose(enc.channel_mean, v.reshape(-1, 2).mean(0))
    with pytest.raises(ValueError, match="force history"):
        enc(torch.zeros(5, 12, 2), torch.ones(5, 12, dtype=torch.bool))
    with pytest.raises(ValueError, match="width"):
        ForceFusedOutProj(64, 7, CFG)


def test_layernorm_over_two_channels_discards_strength():
    """Why the default normalisation is not LayerNorm(2): it maps [s, Δs] to ±[1, −1]."""
    ln = nn.LayerNorm(2, elementwise_affine=False)
    weak, strong = torch.tensor([[1.0, 0.5]]), torch.tensor([[40.0, 0.5]])
    assert torch.allclose(ln(weak), ln(strong), atol=1e-3)
    enc = ForceTokenEncoder(CFG)
    m = torch.ones(1, 13, dtype=torch.bool)
    a = enc(weak.expand(13, 2)[None], m)
    b = enc(strong.expand(13, 2)[None], m)
    assert not torch.allclose(a, b)  # the channel standardisation keeps it


def test_inference_caches_tokens_per_query_and_matches_uncached():
    _, fused = make()
    with torch.no_grad():
        fused.alpha_f.fill_(0.5)
    z = torch.randn(2, 10, 32)
    v, m = history()
    fused.set_force_context(v, m)
    with torch.no_grad():
        first, second = fused(z), fused(z)
        assert fused._token_cache is not None
    with torch.enable_grad():
        uncached = fused(z)
    assert torch.allclose(first, second) and torch.allclose(first, uncached)
    v2, m2 = history()
    fused.set_force_context(v2, m2)  # a new query drops the cache
    assert fused._token_cache is None


def test_folded_inference_attention_equals_multihead_attention():
    """The cached, folded inference path equals nn.MultiheadAttention's (the training path)."""
    _, fused = make(3)
    z = torch.randn(2, 50, 32)
    v, m = history()
    m[0, :5] = False
    with torch.no_grad():
        fused.alpha_f.fill_(1.0)
    fused.set_force_context(v, m)
    with torch.no_grad():
        ours = fused(z)
    with torch.enable_grad():
        ref = fused(z)
    assert torch.allclose(ours, ref, atol=1e-5, rtol=1e-5)
