"""Pre/post-processors of `pi05_force`: π0.5's steps, with the tokenizer named by the config.

`make_pi05_force_pre_post_processors` is found by LeRobot's factory by naming convention. The steps
and their order are π0.5's (`lerobot.policies.pi05.processor_pi05`): rename → batch dim → relative
actions → normalise → state into the prompt (256 bins) → tokenise → device; and unnormalise →
absolute actions → cpu. π0.5's own factory builds its tokenizer step from the PaliGemma hub name (a
gated download), so the pipeline is assembled here from the same LeRobot steps with
`config.tokenizer_name`: the bundled tiny tokenizer ("fwbc:tiny"), a local folder, or the hub name.

The force-history keys (`observation.interaction_*`) are not policy input features, so no step
normalises them; they pass through to the policy, which checks their shape and validity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from lerobot.policies.pi05.processor_pi05 import Pi05PrepareStateTokenizerProcessorStep
from lerobot.processor import (
    AbsoluteActionsProcessorStep,
    ObservationProcessorStep,
    ProcessorStepRegistry,
    RelativeActionsProcessorStep,
    TokenizerProcessorStep,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from fwbc.policy.configuration_pi05_force import PI05ForceConfig
from fwbc.policy.tokenizer import resolve_tokenizer


@ProcessorStepRegistry.register("fwbc_tokenizer_processor")
@dataclass
class FwbcTokenizerProcessorStep(TokenizerProcessorStep):
    """LeRobot's tokenizer step, resolving `tokenizer_name` through fwbc (the bundled "fwbc:tiny", a
    local folder or a hub name) and keeping the name in its saved config, so a pipeline saved with
    `save_pretrained` loads back offline (LeRobot's own step saves no name when given an object)."""

    def __post_init__(self):
        if self.tokenizer is None and self.tokenizer_name is not None:
            self.tokenizer = resolve_tokenizer(self.tokenizer_name)
        super().__post_init__()

    def get_config(self) -> dict[str, Any]:
        return {**super().get_config(), "tokenizer_name": self.tokenizer_name}


def relative_action_mask(config: PI05ForceConfig) -> list[bool]:
    """The per-dimension relative mask of a config's actions (empty: absolute actions); LeRobot's
    step subtracts state[:len(mask)], so the state must be at least as long as the mask."""
    if not config.use_relative_actions:
        return []
    step = RelativeActionsProcessorStep(
        enabled=True, exclude_joints=list(config.relative_exclude_joints), action_names=config.action_feature_names
    )
    return step._build_mask(len(config.action_feature_names or []))  # noqa: SLF001


@ProcessorStepRegistry.register("fwbc_state_drop_processor")
@dataclass
class StateDropProcessorStep(ObservationProcessorStep):
    """Zero the listed dimensions of the normalised `observation.state` (their training mean), so
    they carry no information into π0.5's state tokens. Used for the previous nominal base command:
    a policy that reads its own last command learns to repeat it (the copycat problem of behaviour
    cloning) and does not stop where the operator stopped (docs/policy.md)."""

    dims: list[int] = field(default_factory=list)

    def observation(self, observation: dict) -> dict:
        if not self.dims:
            return observation
        state = observation.get("observation.state")
        if state is None:
            return observation
        state = state.clone()
        state[..., self.dims] = 0.0
        return {**observation, "observation.state": state}

    def get_config(self) -> dict[str, Any]:
        return {"dims": list(self.dims)}

    def transform_features(self, features):
        return features


@ProcessorStepRegistry.register("fwbc_memory_state_processor")
@dataclass
class MemoryStateProcessorStep(ObservationProcessorStep):
    """Append the memory features (`observation.<name>`, each (1,) in [0, 1]) to the normalised
    `observation.state` as 2v − 1 (−1 … +1), so π0.5 reads them as more state tokens (docs/policy.md: the
    wiping pre-grasp and the moment after Place look the same in one frame)."""

    names: list[str] = field(default_factory=list)

    def observation(self, observation: dict) -> dict:
        if not self.names:
            return observation
        state = observation.get("observation.state")
        if state is None:
            return observation
        parts = [state]
        for n in self.names:
            v = observation.get(f"observation.{n}")
            if v is None:
                raise KeyError(f"the policy reads observation.{n} (memory) and the batch has none")
            v = torch.as_tensor(v, dtype=state.dtype, device=state.device).reshape(*state.shape[:-1], 1)
            if not torch.all((v >= 0) & (v <= 1)):
                raise ValueError(f"observation.{n} must be in [0, 1]")
            parts.append(2.0 * v - 1.0)
        return {**observation, "observation.state": torch.cat(parts, dim=-1)}

    def get_config(self) -> dict[str, Any]:
        return {"names": list(self.names)}

    def transform_features(self, features):
        return features


def make_pi05_force_pre_post_processors(
    config: PI05ForceConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[Any, Any]:
    relative = RelativeActionsProcessorStep(
        enabled=config.use_relative_actions,
        exclude_joints=getattr(config, "relative_exclude_joints", []),
        action_names=getattr(config, "action_feature_names", None),
    )
    steps = make_default_policy_processor_steps(config, dataset_stats)
    tokenize = FwbcTokenizerProcessorStep(
        tokenizer_name=config.tokenizer_name,
        max_length=config.tokenizer_max_length,
        padding_side="right",
        padding="max_length",
    )
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        relative,
        steps.normalize,  # before the state tokeniser, which expects the state in [-1, 1]
        StateDropProcessorStep(dims=list(config.state_drop_dims)),
        MemoryStateProcessorStep(names=list(getattr(config, "memory_features", []))),
        Pi05PrepareStateTokenizerProcessorStep(max_state_dim=config.max_state_dim),
        tokenize,
        steps.to_device,
    ]
    output_steps = [
        steps.unnormalize,
        AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative),
        steps.to_cpu,
    ]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
