"""What a policy sees and what it commands, built from the live robot — one function each, used
by collection (the dataset's frames) and deployment (the policy's inputs), so the two cannot drift.

- `policy_state`: `observation.state` (16,), in `STATE_NAMES` order.
- `GripperHeldLatch` (fwbc.data.collect): the episode memory — `observation.gripper_held` (has the gripper held
  something yet), `observation.gripper_held_age` and `observation.gripper_held_age60` (how long ago it latched, full
  at 10 and 60 s), `observation.held_base_dx` / `_dy` (the base's command-odometry travel since the latch), for
  policies trained with `--memory`.
- the 16-D `action` of a frame: `fwbc.control.action.executed_action` (the operator uses it too).
- `Cameras`: offscreen renderings of the three cameras at one size.
- `PolicyObservation` / `policy_batch`: one frame's inputs in the keys and layout of the dataset
  (LeRobot's `observation.*`), ready for the policy's preprocessor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fwbc.control.wbc import roll_pitch_from_quat_wxyz
from fwbc.data.collect import ACTION_NAMES, CAMERAS, MEMORY_KEYS, STATE_NAMES, body_height_m
from fwbc.interaction.buffer import History
from fwbc.robot.interface import ProprioSample

N_STATE, N_ACTION = len(STATE_NAMES), len(ACTION_NAMES)


def policy_state(s: ProprioSample, base_nom_prev: np.ndarray, figures) -> np.ndarray:
    """`observation.state` from one sample and the previous tick's *nominal* base command (the
    actor's own output — never the executed one, which carries the body support / compensation)."""
    roll, pitch = roll_pitch_from_quat_wxyz(s.imu_quat_wxyz)
    return np.asarray(
        [*s.arm_q, s.gripper_q, roll, pitch, *s.imu_gyro, *base_nom_prev, body_height_m(s.leg_q, figures)],
        np.float32,
    )


class Cameras:
    """The sim's cameras rendered offscreen at `image_px` × `image_px` (uint8 HWC); the model itself
    turns shadows and multisampling off (robot/mjcf.py)."""

    def __init__(self, model, image_px: int, names: tuple[str, ...] = CAMERAS):
        import mujoco

        self.names, self.image_px = tuple(names), int(image_px)
        self._r = mujoco.Renderer(model, self.image_px, self.image_px)

    def render(self, data) -> dict[str, np.ndarray]:
        out = {}
        for c in self.names:
            self._r.update_scene(data, camera=c)
            out[c] = self._r.render().copy()
        return out

    def close(self) -> None:
        self._r.close()


@dataclass
class PolicyObservation:
    """One 15 Hz frame's inputs. Histories: K samples at or before `t_s` (`history_at`)."""

    t_s: float
    tick: int
    state: np.ndarray  # (16,) float32
    task_text: str
    images: dict[str, np.ndarray] = field(default_factory=dict)  # camera → (H, W, 3) uint8
    interaction_gt: History | None = None
    interaction_est: History | None = None
    # `GripperHeldLatch`'s features, name → value in [0, 1] (read by policies trained with --memory;
    # a feature absent here reaches the policy as 0)
    memory: dict[str, float] = field(default_factory=dict)


def policy_batch(obs: PolicyObservation, cameras: tuple[str, ...], force_source: str) -> dict:
    """The frame as the dataset's LeRobot sample (batch of one, images CHW float in [0, 1])."""
    import torch

    batch = {"observation.state": torch.from_numpy(obs.state[None]), "task": [obs.task_text]}
    for name, key in MEMORY_KEYS.items():
        batch[key] = torch.tensor([[float(obs.memory.get(name, 0.0))]], dtype=torch.float32)
    for c in cameras:
        if c not in obs.images:
            raise KeyError(f"the policy needs camera {c!r}; the runtime renders {sorted(obs.images)}")
        img = torch.from_numpy(obs.images[c]).permute(2, 0, 1).float() / 255.0
        batch[f"observation.images.{c}"] = img[None]
    if force_source != "none":
        h = obs.interaction_est if force_source == "estimated" else obs.interaction_gt
        if h is None:
            raise ValueError(f"the policy needs the {force_source} force history and the loop has none")
        tag = "est" if force_source == "estimated" else "gt"
        batch[f"observation.interaction_{tag}"] = torch.from_numpy(h.values.astype(np.float32)[None])
        batch[f"observation.interaction_{tag}_mask"] = torch.from_numpy(h.mask[None])
    return batch
