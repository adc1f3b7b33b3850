"""`lerobot-eval --env.type=fwbc --env.task=door …`: fwbc's task env (`fwbc.runtime.env.TaskEnv`) as a
LeRobot env. Each env step is one 15 Hz frame of the robot's own loop: the 200 Hz chain (HSR-Force →
descriptors → compensation → WBC) runs inside, as it would on the robot. Observations: `pixels`
(the three cameras), `agent_pos` (`observation.state`), `force_history` (13, 2) and
`force_history_mask` (13,) — the estimated or ground-truth history, as `force_source` says (it must
match the policy's). Success (`info["is_success"]`) is the task's final stage."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

CAMERAS = ("base", "hand", "third")


@EnvConfig.register_subclass("fwbc")
@dataclass
class FwbcEnv(EnvConfig):
    task: str | None = "door"  # door | door_no_closer | wipe | pick_place
    fps: int = 15
    image_px: int = 64
    force_source: str = "estimated"  # estimated | gt | none
    compensation: str = "on"  # off | on | gt
    episode_seconds: float | None = None  # default: the task's time limit
    variant: str = ""
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        px = self.image_px
        self.features = {
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(16,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(16,)),
            **{f"pixels/{c}": PolicyFeature(type=FeatureType.VISUAL, shape=(px, px, 3)) for c in CAMERAS},
        }
        self.features_map = {
            "action": "action",
            "agent_pos": "observation.state",
            **{f"pixels/{c}": f"observation.images.{c}" for c in CAMERAS},
        }

    @property
    def gym_kwargs(self) -> dict:
        return {
            "task": self.task,
            "image_px": self.image_px,
            "force_source": self.force_source,
            "compensation": self.compensation,
            "variant": self.variant,
            "max_seconds": self.episode_seconds,
            "render_mode": "rgb_array",
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        from fwbc.runtime.env import TaskEnv

        cls = gym.vector.AsyncVectorEnv if (use_async_envs and n_envs > 1) else gym.vector.SyncVectorEnv
        kwargs = self.gym_kwargs
        return {"fwbc": {0: cls([lambda: TaskEnv(**kwargs) for _ in range(n_envs)])}}


__all__ = ["FwbcEnv"]
