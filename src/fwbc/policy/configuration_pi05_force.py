"""Config of the force-conditioned π0.5 (`pi05_force`): π0.5's config plus the force settings.

Force settings (paper §Interaction-Conditioned Action Generation, DESIGN §1): K = 13 descriptor
samples [s, Δs] (60 ms at 200 Hz), N_int force tokens of the action-expert width, α_f (starts at 0,
so an untrained fusion is exactly π0.5), and where the descriptor history comes from:
  estimated — `observation.interaction_est` (an estimator's history, rebuilt causally from the stream)
  gt        — `observation.interaction_gt` (the simulator's ground-truth contact torque)
  none      — no force context: the policy is plain π0.5 (its force modules are never used)

Size presets: "pi05" builds the real π0.5 (paligemma_variant / action_expert_variant, as LeRobot);
"tiny" keeps π0.5's code path (PaliGemma + Gemma expert joint attention, adaRMS time conditioning,
flow matching, state tokenised into the prompt) at a size that trains on a CPU, with a small SigLIP,
a small vocabulary and a local word-level tokenizer (nothing is downloaded). `tiny_config()` gives it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import PreTrainedConfig
from lerobot.policies.pi05.configuration_pi05 import PI05Config
from lerobot.utils.constants import OBS_STR

from fwbc.data.collect import MEMORY_KEYS
from fwbc.interaction.buffer import HISTORY_K

FORCE_SOURCES = ("estimated", "gt", "none")
SIZE_PRESETS = ("pi05", "tiny")
MEMORY_FEATURES = tuple(MEMORY_KEYS)  # batch key observation.<name>, shape (1,), in [0, 1]
INTERACTION_PREFIX = f"{OBS_STR}.interaction"
TINY_TOKENIZER = "fwbc:tiny"  # resolved to the tokenizer bundled with fwbc (fwbc.policy.tokenizer)


def force_keys(source: str) -> tuple[str, str]:
    """(values key, mask key) of the batch for a force source."""
    if source not in ("estimated", "gt"):
        raise ValueError(f"force source {source!r} has no batch keys")
    tag = "est" if source == "estimated" else "gt"
    return f"{INTERACTION_PREFIX}_{tag}", f"{INTERACTION_PREFIX}_{tag}_mask"


@PreTrainedConfig.register_subclass("pi05_force")
@dataclass
class PI05ForceConfig(PI05Config):
    size_preset: str = "pi05"
    force_source: str = "estimated"
    force_k: int = HISTORY_K
    force_channels: int = 2
    force_n_tokens: int = 4
    force_gru_hidden: int = 128
    force_heads: int = 8
    force_alpha_init: float = 0.0
    force_norm: str = "channel"
    tokenizer_name: str = "google/paligemma-3b-pt-224"
    # sizes of the "tiny" preset (ignored by "pi05"); joint attention needs 8 heads in both streams
    tiny_width: int = 64
    tiny_expert_width: int = 64
    tiny_depth: int = 2
    tiny_mlp_dim: int = 128
    tiny_head_dim: int = 16
    tiny_vocab_size: int = 512
    tiny_vision_width: int = 32
    tiny_vision_depth: int = 1
    tiny_vision_heads: int = 2
    tiny_patch_size: int = 8
    # flow-matching noise scale at inference (1 = π0.5's N(0, I); 0 = deterministic, the flow's
    # image of the origin): an inference setting that ships with the checkpoint (docs/policy.md)
    inference_noise_scale: float = 1.0
    # observation.state dimensions zeroed after normalisation (set from `state_drop` names at training)
    state_drop_dims: list[int] = field(default_factory=list)
    # memory features appended to the normalised state as 2v − 1 (`observation.gripper_held`: has the
    # gripper held something this episode; `observation.gripper_held_age{,60}`: how long ago it latched;
    # fwbc.data.collect.GripperHeldLatch), from `--memory`
    memory_features: list[str] = field(default_factory=list)
    # names of the action dimensions grouped for evaluation (set from the dataset by fwbc)
    action_groups: dict[str, list[int]] = field(default_factory=dict)

    def __post_init__(self):
        super().__post_init__()
        if self.size_preset not in SIZE_PRESETS:
            raise ValueError(f"size_preset must be one of {SIZE_PRESETS}, got {self.size_preset!r}")
        if self.force_source not in FORCE_SOURCES:
            raise ValueError(f"force_source must be one of {FORCE_SOURCES}, got {self.force_source!r}")
        unknown = sorted(set(self.memory_features) - set(MEMORY_FEATURES))
        if unknown:
            raise ValueError(f"memory_features: unknown {unknown}; known {list(MEMORY_FEATURES)}")
        if not 0.0 <= self.inference_noise_scale <= 1.0:
            raise ValueError(f"inference_noise_scale must be in [0, 1], got {self.inference_noise_scale}")
        if self.force_k < 1 or self.force_channels < 1 or self.force_n_tokens < 1:
            raise ValueError("force_k, force_channels and force_n_tokens must be ≥ 1")

    def validate_features(self) -> None:
        # The force history feeds the fusion module (with its own normalisation), not π0.5's state
        # path: keep it out of the input features that the normaliser and the state tokeniser see.
        for key in [k for k in self.input_features if k.startswith(INTERACTION_PREFIX)]:
            del self.input_features[key]
        super().validate_features()

    @property
    def force_batch_keys(self) -> tuple[str, str] | None:
        return None if self.force_source == "none" else force_keys(self.force_source)


# the "small" CPU preset: the tiny backbone code at 2x the width, 1.5x the depth, 2x the MLP and
# 1.5x the vision width (1.6 M parameters, ≈ 2x tiny's step time: benchmarks/policy_presets.py);
# two 64 px variants cost 3.8x and 6.4x tiny per step on one core (measured, not kept)
SMALL_SIZES = dict(
    tiny_width=128,
    tiny_expert_width=128,
    tiny_depth=3,
    tiny_mlp_dim=256,
    tiny_vision_width=48,
    tiny_vision_depth=1,
    tiny_vision_heads=2,
)


def small_config(**overrides) -> PI05ForceConfig:
    """The larger CPU preset (issue 14): π0.5's code path at 1.6 M parameters, 48 px."""
    return tiny_config(**{**SMALL_SIZES, **overrides})


def tiny_config(**overrides) -> PI05ForceConfig:
    """The CPU preset: ~0.4 M parameters, images resized to 48 px inside π0.5, 15-step chunks (1 s at 15 Hz)."""
    base = dict(
        size_preset="tiny",
        dtype="float32",
        image_resolution=(48, 48),
        chunk_size=15,
        n_action_steps=8,
        tokenizer_max_length=64,
        tokenizer_name=TINY_TOKENIZER,
        optimizer_lr=1e-3,
        optimizer_weight_decay=1e-4,
        scheduler_warmup_steps=50,
        scheduler_decay_steps=3000,
        scheduler_decay_lr=1e-4,
        num_inference_steps=10,
        device="cpu",
    )
    base.update(overrides)
    return PI05ForceConfig(**base)
