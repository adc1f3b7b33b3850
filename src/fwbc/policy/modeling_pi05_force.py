"""`pi05_force`: LeRobot 0.6.1's π0.5 with force tokens fused right before `action_out_proj`.

Only two things differ from `lerobot.policies.pi05` (whose code is used, not copied):
1. `PI05ForcePytorch` replaces `action_out_proj` by `fwbc.interaction.fusion.ForceFusedOutProj`
   (an `nn.Linear` subclass with the same weight/bias keys), so the flow-matching loss and every
   Euler step of `sample_actions` go through the fusion. With the "tiny" preset it also builds a
   small PaliGemma + Gemma expert (`TinyPaliGemmaWithExpertModel`) instead of the 2B/300M ones.
2. `PI05ForcePolicy.forward` / `predict_action_chunk` set the force context — the K-sample
   descriptor history and its validity mask taken from the batch (history_at(t): samples at or
   before the query, never later) — before calling π0.5's own code. Force tokens are computed once
   per query and reused by all denoising steps (the fusion caches them while gradients are off).

`from_pretrained` is strict: it loads a π0.5 or pi05_force checkpoint and raises
`CheckpointMismatchError` unless the only missing keys are the new force modules (and, for a
pi05_force checkpoint, none), and nothing is unexpected — LeRobot's π0.5 loader would instead return
random weights with only a printed warning.
"""

from __future__ import annotations

import builtins
from pathlib import Path

import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies.pi05.configuration_pi05 import PI05Config
from lerobot.policies.pi05.modeling_pi05 import PaliGemmaWithExpertModel, PI05Policy, PI05Pytorch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from fwbc.interaction.fusion import ForceFusedOutProj, ForceTokenConfig
from fwbc.policy.configuration_pi05_force import PI05ForceConfig

FORCE_MODULE_PREFIX = "model.action_out_proj."
FORCE_MODULE_NAMES = ("encoder.", "cross_attn.", "gate.", "alpha_f")


class CheckpointMismatchError(ValueError):
    """A checkpoint does not match the pi05_force architecture (or could not be read)."""


# what a Gymnasium env's `force_history` / `force_history_mask` arrive as through LeRobot's env wrapper
ENV_FORCE_KEY = "observation.force_history"


def is_force_key(key: str) -> bool:
    return key.startswith(FORCE_MODULE_PREFIX) and key[len(FORCE_MODULE_PREFIX) :].startswith(FORCE_MODULE_NAMES)


class _Sizes:
    """The fields of lerobot's GemmaConfig (width, depth, mlp_dim, heads, kv heads, head_dim)."""

    def __init__(self, width, depth, mlp_dim, num_heads, num_kv_heads, head_dim):
        self.width, self.depth, self.mlp_dim = width, depth, mlp_dim
        self.num_heads, self.num_kv_heads, self.head_dim = num_heads, num_kv_heads, head_dim


class TinyPaliGemmaWithExpertModel(PaliGemmaWithExpertModel):
    """π0.5's PaliGemma + expert at a CPU size: same classes and forward, small SigLIP and vocabulary.

    `PaliGemmaWithExpertModel.__init__` hard-codes the 257 152-token vocabulary, SigLIP So400m's MLP
    and a 2048-wide projection; this `__init__` sets those from the config and otherwise builds the
    same modules (PaliGemmaForConditionalGenerationWithPiGemma + PiGemmaForCausalLM with adaRMS)."""

    def __init__(self, config: PI05ForceConfig):
        from lerobot.policies.pi_gemma import PaliGemmaForConditionalGenerationWithPiGemma, PiGemmaForCausalLM
        from transformers import CONFIG_MAPPING

        nn.Module.__init__(self)
        self.freeze_vision_encoder = config.freeze_vision_encoder
        self.train_expert_only = config.train_expert_only
        vlm, expert = tiny_sizes(config)
        vocab = config.tiny_vocab_size
        hf = CONFIG_MAPPING["paligemma"]()
        hf._vocab_size = vocab  # noqa: SLF001
        hf.image_token_index = vocab
        hf.projection_dim = vlm.width
        t = hf.text_config
        t.hidden_size, t.intermediate_size, t.num_attention_heads = vlm.width, vlm.mlp_dim, vlm.num_heads
        t.head_dim, t.num_hidden_layers, t.num_key_value_heads = vlm.head_dim, vlm.depth, vlm.num_kv_heads
        t.hidden_activation, t.dtype, t.vocab_size = "gelu_pytorch_tanh", "float32", vocab
        t.use_adarms, t.adarms_cond_dim = False, None
        v = hf.vision_config
        v.image_size, v.patch_size = config.image_resolution[0], config.tiny_patch_size
        v.hidden_size, v.intermediate_size = config.tiny_vision_width, 2 * config.tiny_vision_width
        v.num_hidden_layers, v.num_attention_heads = config.tiny_vision_depth, config.tiny_vision_heads
        v.projection_dim, v.projector_hidden_act, v.dtype = vlm.width, "gelu_fast", "float32"
        expert_hf = CONFIG_MAPPING["gemma"](
            head_dim=expert.head_dim,
            hidden_size=expert.width,
            intermediate_size=expert.mlp_dim,
            num_attention_heads=expert.num_heads,
            num_hidden_layers=expert.depth,
            num_key_value_heads=expert.num_kv_heads,
            vocab_size=vocab,
            hidden_activation="gelu_pytorch_tanh",
            dtype="float32",
            use_adarms=True,
            adarms_cond_dim=expert.width,
        )
        self.paligemma = PaliGemmaForConditionalGenerationWithPiGemma(config=hf)
        self.gemma_expert = PiGemmaForCausalLM(config=expert_hf)
        self.gemma_expert.model.embed_tokens = None
        self.to_bfloat16_for_selected_params(config.dtype)
        self._set_requires_grad()


def tiny_sizes(config: PI05ForceConfig) -> tuple[_Sizes, _Sizes]:
    # 8 heads and equal head_dim in both streams: π0.5's joint attention concatenates their Q/K/V
    vlm = _Sizes(config.tiny_width, config.tiny_depth, config.tiny_mlp_dim, 8, 1, config.tiny_head_dim)
    expert = _Sizes(config.tiny_expert_width, config.tiny_depth, config.tiny_mlp_dim, 8, 1, config.tiny_head_dim)
    return vlm, expert


def force_token_config(config: PI05ForceConfig, width: int) -> ForceTokenConfig:
    return ForceTokenConfig(
        k=config.force_k,
        channels=config.force_channels,
        gru_hidden=config.force_gru_hidden,
        n_tokens=config.force_n_tokens,
        width=width,
        norm=config.force_norm,
        n_heads=config.force_heads,
        alpha_init=config.force_alpha_init,
    )


class PI05ForcePytorch(PI05Pytorch):
    def __init__(self, config: PI05ForceConfig, rtc_processor=None):
        if config.size_preset == "tiny":
            # PI05Pytorch.__init__ with the tiny backbone: the same attributes, built here because the
            # parent constructs the 2B/300M backbone unconditionally
            nn.Module.__init__(self)
            self.config = config
            self.rtc_processor = rtc_processor
            _, expert = tiny_sizes(config)
            if config.image_resolution[0] != config.image_resolution[1]:
                raise ValueError(f"PaliGemma expects square images, got {config.image_resolution}")
            self.paligemma_with_expert = TinyPaliGemmaWithExpertModel(config)
            self.action_in_proj = nn.Linear(config.max_action_dim, expert.width)
            self.action_out_proj = nn.Linear(expert.width, config.max_action_dim)
            self.time_mlp_in = nn.Linear(expert.width, expert.width)
            self.time_mlp_out = nn.Linear(expert.width, expert.width)
            self.gradient_checkpointing_enabled = False
            if config.compile_model:
                raise ValueError("compile_model is not supported with the tiny preset")
        else:
            super().__init__(config, rtc_processor=rtc_processor)
        out = self.action_out_proj
        self.action_out_proj = ForceFusedOutProj.from_linear(out, force_token_config(config, out.in_features))


class PI05ForcePolicy(PI05Policy):
    config_class = PI05ForceConfig
    name = "pi05_force"

    def __init__(self, config: PI05ForceConfig, **kwargs):
        if not isinstance(config, PI05ForceConfig):
            raise TypeError(f"PI05ForcePolicy needs a PI05ForceConfig, got {type(config).__name__}")
        # PI05Policy.__init__ builds PI05Pytorch; build ours instead, keeping everything else
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self.init_rtc_processor()
        self.model = PI05ForcePytorch(config, rtc_processor=self.rtc_processor)
        if config.gradient_checkpointing:
            self.model.gradient_checkpointing_enable()
        self.model.to(config.device)
        self.reset()

    @property
    def fusion(self) -> ForceFusedOutProj:
        return self.model.action_out_proj

    # ---- force context ----------------------------------------------------------------------
    def _set_force_context(self, batch: dict[str, Tensor]) -> None:
        keys = self.config.force_batch_keys
        if keys is None:
            self.fusion.set_force_context(None)
            return
        vk, mk = keys
        if vk not in batch and ENV_FORCE_KEY in batch:  # from an env (lerobot-eval): the env chose the source
            vk, mk = ENV_FORCE_KEY, ENV_FORCE_KEY + "_mask"
        if vk not in batch or mk not in batch:
            raise KeyError(
                f"pi05_force with force_source={self.config.force_source!r} needs batch keys {vk!r} and {mk!r} "
                f"(the K={self.config.force_k} descriptor history and its mask); got {sorted(batch)}"
            )
        values, mask = batch[vk], batch[mk]
        b = values.shape[0]
        want = (b, self.config.force_k, self.config.force_channels)
        if tuple(values.shape) != want or tuple(mask.shape) != want[:2]:
            raise ValueError(
                f"{vk} must be {want} with mask {want[:2]}, got {tuple(values.shape)}, {tuple(mask.shape)}"
            )
        mask = mask.bool()
        finite = torch.isfinite(values)
        if not bool(finite.all()):  # rare: only masked samples may be non-finite, and they become 0
            if not bool((finite | ~mask[..., None]).all()):
                raise ValueError(f"{vk}: non-finite values in samples marked valid")
            values = torch.where(mask[..., None], values, torch.zeros_like(values))
        device = self.fusion.weight.device
        self.fusion.set_force_context(values.to(device=device, dtype=torch.float32), mask.to(device))

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean"):
        self._set_force_context(batch)  # kept set: gradient checkpointing recomputes the projection
        return super().forward(batch, reduction=reduction)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        self._set_force_context(batch)  # resets the token cache: tokens once per query
        try:
            return super().predict_action_chunk(batch, **kwargs)
        finally:
            self.fusion.set_force_context(None)

    # ---- strict loading --------------------------------------------------------------------
    @classmethod
    def from_pretrained(
        cls: builtins.type[PI05ForcePolicy],
        pretrained_name_or_path: str | Path,
        *,
        config: PreTrainedConfig | None = None,
        local_files_only: bool = False,
        revision: str | None = None,
        cache_dir: str | Path | None = None,
        strict: bool = True,
        force_overrides: dict | None = None,
        **kwargs,
    ) -> PI05ForcePolicy:
        """Load π0.5 or pi05_force weights; raise CheckpointMismatchError on anything but the
        expected missing force modules (a π0.5 checkpoint) or an exact match (pi05_force).
        `force_overrides` (e.g. {"force_source": "gt"}) set force fields when upgrading a π0.5
        config; other keyword arguments of LeRobot's signature are accepted and ignored."""
        if pretrained_name_or_path is None:
            raise ValueError("pretrained_name_or_path is required")
        try:
            if config is None:
                config = PreTrainedConfig.from_pretrained(
                    pretrained_name_or_path, local_files_only=local_files_only, revision=revision, cache_dir=cache_dir
                )
            from transformers.utils import cached_file

            weights = cached_file(
                str(pretrained_name_or_path),
                "model.safetensors",
                local_files_only=local_files_only,
                revision=revision,
                cache_dir=cache_dir,
            )
            from safetensors.torch import load_file

            state = load_file(weights)
        except Exception as e:  # a missing file or hub error must not become random weights
            raise CheckpointMismatchError(f"cannot read a checkpoint from {pretrained_name_or_path}: {e}") from e
        if not isinstance(config, PI05ForceConfig):
            if not isinstance(config, PI05Config):
                raise CheckpointMismatchError(
                    f"{pretrained_name_or_path} is a {type(config).__name__}, not a π0.5 / pi05_force checkpoint"
                )
            config = upgrade_config(config, **(force_overrides or {}))
        policy = cls(config)
        load_strict(policy, state, str(pretrained_name_or_path))
        policy.eval()
        return policy


def upgrade_config(config: PI05Config, **force_overrides) -> PI05ForceConfig:
    """A pi05_force config with every π0.5 setting of `config` and the force defaults (or overrides)."""
    import dataclasses

    fields = {f.name: getattr(config, f.name) for f in dataclasses.fields(PI05Config) if f.init}
    fields.update(force_overrides)
    return PI05ForceConfig(**fields)


def key_problems(missing: list[str], unexpected: list[str], checkpoint_has_force: bool) -> list[str]:
    """What is wrong with a load: anything missing but the force modules (and, from a pi05_force
    checkpoint, anything at all), or anything unexpected. Empty when the load is acceptable."""
    bad_missing = [k for k in missing if checkpoint_has_force or not is_force_key(k)]
    problems = []
    if bad_missing:
        problems.append(f"{len(bad_missing)} missing keys (e.g. {bad_missing[:3]})")
    if unexpected:
        problems.append(f"{len(unexpected)} unexpected keys (e.g. {list(unexpected)[:3]})")
    return problems


def load_strict(policy: PI05ForcePolicy, state: dict[str, Tensor], source: str = "checkpoint") -> None:
    """Load a state dict (π0.5's key conventions are fixed first) and check the key sets."""
    fixed = policy._fix_pytorch_state_dict_keys(state, policy.config)
    remapped = {k if k.startswith("model.") else f"model.{k}": v for k, v in fixed.items()}
    missing, unexpected = policy.load_state_dict(remapped, strict=False)
    problems = key_problems(list(missing), list(unexpected), any(is_force_key(k) for k in remapped))
    if problems:
        raise CheckpointMismatchError(
            f"{source} does not match pi05_force ({policy.config.size_preset} preset): "
            + "; ".join(problems)
            + ". Only the force modules may be missing, and only from a plain π0.5 checkpoint."
        )


__all__ = [
    "CheckpointMismatchError",
    "PI05ForcePolicy",
    "PI05ForcePytorch",
    "TinyPaliGemmaWithExpertModel",
    "key_problems",
    "load_strict",
    "upgrade_config",
]
