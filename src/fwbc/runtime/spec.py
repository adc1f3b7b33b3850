"""What a policy checkpoint expects of the robot, read from the checkpoint itself (one source):
image size and cameras, state and action layout, rates, chunking and the force source.
`check_compatible` refuses a mismatch with the loop's settings instead of resizing silently."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from fwbc.data.collect import ACTION_NAMES, CAMERAS, STATE_NAMES
from fwbc.robot.interface import POLICY_HZ


class PolicySpecError(ValueError):
    """A checkpoint does not fit the robot or the loop it is run on (the message says how)."""


@dataclass(frozen=True)
class PolicySpec:
    policy_type: str
    image_px: int | None  # None: no cameras
    cameras: tuple[str, ...]
    state_dim: int
    action_dim: int
    chunk_size: int
    n_action_steps: int
    fps: int
    force_source: str  # none | estimated | gt
    memory: tuple[str, ...] = ()  # memory features read besides the state, e.g. ("gripper_held",)

    @classmethod
    def from_config(cls, cfg) -> PolicySpec:
        feats = cfg.input_features
        cams, sizes = [], set()
        for k, f in feats.items():
            if k.startswith("observation.images."):
                cams.append(k.removeprefix("observation.images."))
                c, h, w = f.shape
                if c != 3 or h != w:
                    raise PolicySpecError(f"{k}: expected square RGB images (3, N, N), the checkpoint says {f.shape}")
                sizes.add(h)
        if len(sizes) > 1:
            raise PolicySpecError(f"cameras at different sizes {sorted(sizes)}: the runtime renders one size")
        state = feats.get("observation.state")
        if state is None:
            raise PolicySpecError("the checkpoint has no observation.state input")
        return cls(
            policy_type=str(getattr(cfg, "type", "pi05_force")),
            image_px=sizes.pop() if sizes else None,
            cameras=tuple(c for c in CAMERAS if c in cams) + tuple(c for c in cams if c not in CAMERAS),
            state_dim=int(state.shape[0]),
            action_dim=int(cfg.output_features["action"].shape[0]),
            chunk_size=int(cfg.chunk_size),
            n_action_steps=int(cfg.n_action_steps),
            fps=POLICY_HZ,
            force_source=str(getattr(cfg, "force_source", "none")),
            memory=tuple(getattr(cfg, "memory_features", None) or ()),
        )

    def to_json(self) -> dict:
        return asdict(self)


def check_compatible(spec: PolicySpec, image_px: int | None = None) -> None:
    """Raise PolicySpecError naming each mismatch between the checkpoint and this robot / loop."""
    problems = []
    if spec.state_dim != len(STATE_NAMES):
        problems.append(f"state has {spec.state_dim} dims, this robot's observation.state has {len(STATE_NAMES)}")
    if spec.action_dim != len(ACTION_NAMES):
        problems.append(f"action has {spec.action_dim} dims, this robot's action has {len(ACTION_NAMES)}")
    unknown = [c for c in spec.cameras if c not in CAMERAS]
    if unknown:
        problems.append(f"cameras {unknown} do not exist on this robot ({', '.join(CAMERAS)})")
    if image_px is not None and spec.image_px is not None and image_px != spec.image_px:
        problems.append(f"trained on {spec.image_px} px images, the loop was asked for {image_px} px")
    if not 1 <= spec.n_action_steps <= spec.chunk_size:
        problems.append(f"n_action_steps {spec.n_action_steps} outside 1..chunk_size {spec.chunk_size}")
    if spec.force_source not in ("none", "estimated", "gt"):
        problems.append(f"unknown force source {spec.force_source!r}")
    if problems:
        raise PolicySpecError("policy checkpoint does not fit: " + "; ".join(problems))
