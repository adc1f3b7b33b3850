"""Force tokens and their gated cross-attention fusion into the action expert (paper Eq. 10–13).

`ForceTokenEncoder`: D_int (B, K, 2) → normalisation → GRU over the K samples → N_int tokens of the
action-expert width (1024 for π0.5's Gemma 300M expert).

Normalisation (docs/interaction.md): the default is a per-channel standardisation with statistics
fitted on training data and stored as buffers, followed by a learned affine. A LayerNorm over the
2 channels of one sample (`norm="layernorm"`, kept for the ablation) maps every sample [s, Δs] to
±γ·[1, −1] + β: it keeps only sign(s − Δs) and discards the contact strength.

`ForceFusedOutProj`: a drop-in replacement for π0.5's `action_out_proj` (an `nn.Linear`), with the
same `weight`/`bias` keys, computing Linear(Z + α_f · g_t · CrossAttn(Q = Z, K = V = tokens)).
α_f starts at 0, so at initialisation (and whenever no force context is set, or none of a batch
element's samples is valid) the output is exactly the plain Linear's. g_t is a learned gate on the
pooled tokens, multiplied by force presence (any valid sample in the history).
"""

from __future__ import annotations

import contextlib
from dataclasses import asdict, dataclass
from typing import NamedTuple

import torch
from torch import nn

from fwbc.interaction.buffer import HISTORY_K


@dataclass(frozen=True)
class ForceTokenConfig:
    k: int = HISTORY_K
    channels: int = 2
    gru_hidden: int = 128
    n_tokens: int = 4
    width: int = 1024
    norm: str = "channel"  # "channel" (fitted standardisation) or "layernorm" (ablation)
    n_heads: int = 8
    alpha_init: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


class ForceTokenEncoder(nn.Module):
    def __init__(self, cfg: ForceTokenConfig):
        super().__init__()
        if cfg.norm not in ("channel", "layernorm"):
            raise ValueError(f"unknown norm {cfg.norm!r}")
        self.cfg = cfg
        self.register_buffer("channel_mean", torch.zeros(cfg.channels))
        self.register_buffer("channel_std", torch.ones(cfg.channels))
        self.norm = nn.LayerNorm(cfg.channels)  # affine used by both modes; LN statistics only in "layernorm"
        self.gru = nn.GRU(cfg.channels + 1, cfg.gru_hidden, batch_first=True)  # +1: the sample's mask
        self.to_tokens = nn.Linear(cfg.gru_hidden, cfg.n_tokens * cfg.width)

    @torch.no_grad()
    def fit_normalisation(self, values: torch.Tensor, mask: torch.Tensor) -> None:
        """Set the channel statistics from training histories (values (N, K, C), mask (N, K))."""
        v = values[mask.bool()]
        if len(v) < 2:
            raise ValueError("fit_normalisation needs at least two valid samples")
        self.channel_mean.copy_(v.mean(0))
        self.channel_std.copy_(v.std(0).clamp_min(1e-6))

    def forward(self, values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """values (B, K, C), mask (B, K) bool → tokens (B, N_int, width)."""
        b, k, c = values.shape
        if (k, c) != (self.cfg.k, self.cfg.channels) or mask.shape != (b, k):
            raise ValueError(
                f"force history must be (B, {self.cfg.k}, {self.cfg.channels}) with mask (B, "
                f"{self.cfg.k}), got {tuple(values.shape)} and {tuple(mask.shape)}"
            )
        m = mask.to(values.dtype).unsqueeze(-1)
        if self.cfg.norm == "layernorm":
            x = self.norm(values)
        else:
            x = (values - self.channel_mean) / self.channel_std * self.norm.weight + self.norm.bias
        x = torch.cat([x * m, m], dim=-1)  # masked samples enter as zeros, flagged
        _, h = self.gru(x)
        return self.to_tokens(h[-1]).view(b, self.cfg.n_tokens, self.cfg.width)


class _FoldedQuery(NamedTuple):
    w_cat: torch.Tensor  # (B, W, out + H·N): [Wᵀ | folded queries]
    b_cat: torch.Tensor  # (B, 1, out + H·N): [Linear bias + α_f g_t b_o Wᵀ | folded query bias]
    v_out: torch.Tensor  # (B, H·N, out): α_f g_t · values · out_proj · Wᵀ
    heads: int
    tokens: int
    inert: bool


class ForceFusedOutProj(nn.Linear):
    """`nn.Linear` whose input is first fused with force tokens set by `set_force_context`."""

    def __init__(
        self, in_features: int, out_features: int, cfg: ForceTokenConfig, bias: bool = True, device=None, dtype=None
    ):
        super().__init__(in_features, out_features, bias=bias, device=device, dtype=dtype)
        if cfg.width != in_features:
            raise ValueError(f"force token width {cfg.width} must equal the projection's input width {in_features}")
        self.force_cfg = cfg
        self.encoder = ForceTokenEncoder(cfg)
        self.cross_attn = nn.MultiheadAttention(in_features, cfg.n_heads, batch_first=True)
        self.gate = nn.Linear(in_features, 1)
        self.alpha_f = nn.Parameter(torch.tensor(float(cfg.alpha_init)))
        self._context: tuple[torch.Tensor, torch.Tensor] | None = None
        self._token_cache: tuple[torch.Tensor, torch.Tensor] | None = None

    @classmethod
    def from_linear(cls, linear: nn.Linear, cfg: ForceTokenConfig) -> ForceFusedOutProj:
        """Wrap an existing output projection, keeping its weights (and device/dtype)."""
        new = cls(
            linear.in_features,
            linear.out_features,
            cfg,
            bias=linear.bias is not None,
            device=linear.weight.device,
            dtype=linear.weight.dtype,
        )
        with torch.no_grad():
            new.weight.copy_(linear.weight)
            if linear.bias is not None:
                new.bias.copy_(linear.bias)
        return new

    def set_force_context(self, values: torch.Tensor | None, mask: torch.Tensor | None = None) -> None:
        """Set the force history for the next forward passes (kept until changed: with gradient
        checkpointing the projection is recomputed during backward and must see the same context)."""
        self._token_cache = None
        if values is None:
            self._context = None
            return
        if mask is None:
            raise ValueError("set_force_context: a validity mask is required with the values")
        self._context = (values, mask.bool())

    @contextlib.contextmanager
    def force_context(self, values: torch.Tensor | None, mask: torch.Tensor | None = None):
        prev = self._context
        self.set_force_context(values, mask)
        try:
            yield self
        finally:
            self._context = prev
            self._token_cache = None

    def fuse(self, z: torch.Tensor) -> torch.Tensor:
        """Z̃ = Z + α_f · g_t · CA(Z, tokens); Z unchanged without a context. The plain,
        differentiable path (training, and the rare inference call `forward` cannot fold)."""
        if self._context is None:
            return z
        values, mask = self._checked_context(z)
        enc_dtype = self.encoder.to_tokens.weight.dtype
        tokens = self.encoder(values.to(enc_dtype), mask)
        g = self._gate(tokens, mask)
        attn, _ = self.cross_attn(z.to(enc_dtype), tokens, tokens, need_weights=False)
        return z + (self.alpha_f * g * attn).to(z.dtype)

    def _checked_context(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        values, mask = self._context
        if values.shape[0] != z.shape[0]:
            raise ValueError(f"force context batch {values.shape[0]} != action batch {z.shape[0]}")
        return values, mask

    @torch.no_grad()
    def _inference_cache(self) -> _FoldedQuery:
        """Per-query constants, computed once and reused by every denoising step: the force tokens
        folded into the attention (`_fold_attention`), α_f · g_t folded into the values, the values
        pushed through this Linear's weight, and [Wᵀ | folded queries] so that one matmul per step
        gives both Linear(Z) and the attention scores."""
        if self._token_cache is None:
            values, mask = self._context
            enc_dtype = self.encoder.to_tokens.weight.dtype
            tokens = self.encoder(values.to(enc_dtype), mask)
            q_fold, q_bias, v_fold = self._fold_attention(tokens)
            scale = self.alpha_f * self._gate(tokens, mask)  # (B, 1, 1)
            b, w, h, n = q_fold.shape
            w_t = self.weight.T
            v_out = (scale[..., None] * v_fold).reshape(b, h * n, w) @ w_t  # (B, H·N, out)
            lin_bias = (scale * self.cross_attn.out_proj.bias) @ w_t + (self.bias if self.bias is not None else 0.0)
            self._token_cache = _FoldedQuery(
                w_cat=torch.cat([w_t.expand(b, -1, -1), q_fold.reshape(b, w, h * n)], dim=2),
                b_cat=torch.cat([lin_bias, q_bias.reshape(b, 1, h * n)], dim=2),
                v_out=v_out,
                heads=h,
                tokens=n,
                inert=bool((scale == 0).all()),  # α_f = 0 or no valid sample: exactly the plain Linear
            )
        return self._token_cache

    def _gate(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        present = mask.any(dim=1).to(tokens.dtype)[:, None, None]  # (B, 1, 1)
        return torch.sigmoid(self.gate(tokens.mean(dim=1)))[:, None, :] * present  # (B, 1, 1)

    def _fold_attention(self, tokens: torch.Tensor):
        """Fold the per-query constants of the cross-attention into small matrices.

        With only N_int keys, softmax(q_h k_hᵀ/√d) v_h W_o,h can be computed as
        softmax(Z (W_q,hᵀ k_hᵀ) + b_q,h k_hᵀ) (v_h W_o,hᵀ): per denoising step that is two thin
        matmuls (width × heads·N_int) instead of the width × width query and output projections.
        Equal to `nn.MultiheadAttention` (tests/interaction/test_fusion.py)."""
        ca = self.cross_attn
        w = ca.embed_dim
        h, d = ca.num_heads, ca.head_dim
        wq, wk, wv = ca.in_proj_weight.split(w)
        bq, bk, bv = ca.in_proj_bias.split(w)
        k = (tokens @ wk.T + bk).view(tokens.shape[0], -1, h, d)  # (B, N, H, d)
        v = (tokens @ wv.T + bv).view(tokens.shape[0], -1, h, d)
        scale = d**-0.5
        q_fold = torch.einsum("hdw,bnhd->bwhn", wq.view(h, d, w), k) * scale  # (B, W, H, N)
        q_bias = torch.einsum("hd,bnhd->bhn", bq.view(h, d), k) * scale  # (B, H, N)
        v_fold = torch.einsum("bnhd,ohd->bhno", v, ca.out_proj.weight.view(w, h, d))  # (B, H, N, W)
        return q_fold, q_bias, v_fold

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        enc_dtype = self.encoder.to_tokens.weight.dtype
        if (
            self._context is None
            or torch.is_grad_enabled()
            or z.dim() != 3
            or not z.dtype == self.weight.dtype == enc_dtype
        ):
            return super().forward(self.fuse(z))
        # inference: Linear(Z + A(Z)) = Linear(Z) + A(Z) Wᵀ, with A's values already through Wᵀ
        self._checked_context(z)
        c = self._inference_cache()
        if c.inert:
            return super().forward(z)
        both = torch.baddbmm(c.b_cat, z, c.w_cat)  # (B, T, out + H·N): Linear(Z) + α_f g b_o Wᵀ | scores
        base, scores = both.split((self.out_features, c.heads * c.tokens), dim=2)
        attn = scores.unflatten(2, (c.heads, c.tokens)).softmax(dim=-1).flatten(2)
        return torch.baddbmm(base, attn, c.v_out)
