"""Checkpoint I/O for every fwbc model (DESIGN.md §3), and the registry of shipped checkpoints.

A checkpoint is a folder: `config.json` (the model's kind, the format version, the robot it was
trained for, and the model's own config) + `model.safetensors` (its tensors) + optional JSON side
files (normalisation statistics, a gate's calibration). Never pickle: loading cannot execute code.

Loading is strict and fails with one error type, `CheckpointError`, naming the folder and what is
wrong: missing folder or file, unreadable JSON or tensors (a truncated copy), another model kind,
a newer format, another robot, config fields this version does not know, tensor keys or shapes that
do not match the model. Saving is atomic (written beside the target, then renamed), so an
interrupted save leaves the previous checkpoint intact.

The π0.5 policies are LeRobot checkpoints (`save_pretrained`, safetensors) and keep LeRobot's
layout; their shipped folders are in the same registry.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwbc.robot.description import ROBOT_ID

FORMAT_VERSION = 1
CONFIG = "config.json"
WEIGHTS = "model.safetensors"
_META_KEYS = ("model", "estimator", "fwbc_format", "robot")  # "estimator": the kind key before format 1

_PACKAGE = Path(__file__).resolve().parent.parent
# name → folder inside the installed package
SHIPPED: dict[str, Path] = {
    "hsr_force": _PACKAGE / "estimation" / "checkpoints" / "hsr_force",
    "gmo_si": _PACKAGE / "estimation" / "checkpoints" / "gmo_si",
    "generator": _PACKAGE / "compensation" / "checkpoints" / "generator",
    "tiny_none": _PACKAGE / "policy" / "checkpoints" / "tiny_none",
    "tiny_estimated": _PACKAGE / "policy" / "checkpoints" / "tiny_estimated",
    "tiny_gt": _PACKAGE / "policy" / "checkpoints" / "tiny_gt",
    # the CPU recipe's base checkpoints (benchmarks/policy_recipe.py stage 2): DAgger starting
    # points, not competent policies (docs/policy.md)
    "small_none_base": _PACKAGE / "policy" / "checkpoints" / "small_none_base",
    "small_estimated_base": _PACKAGE / "policy" / "checkpoints" / "small_estimated_base",
    "small_none_round1": _PACKAGE / "policy" / "checkpoints" / "small_none_round1",
    "small_estimated_round1": _PACKAGE / "policy" / "checkpoints" / "small_estimated_round1",
    # agg1 with the door labeller, training seed 0: the driver of the next DAgger round (it reaches the
    # handle; door Push 4 / 27 validation seeds), not a better policy than round 1 (docs/policy.md)
    "small_estimated_agg1L": _PACKAGE / "policy" / "checkpoints" / "small_estimated_agg1L",
    # demonstrations + DART, `--memory gripper_held`, training seed 0; ships executing whole chunks
    # (n_action_steps 15) deterministically (noise 0): on validation door Cross 5 / 9, wiping Pick 3 / 9
    # (27 door seeds: Cross 11; 18 wiping seeds: Pick 4; door test seeds 50000–50024: Cross 44 %,
    # docs/benchmark.md); short of the targets
    "small_estimated_dartM": _PACKAGE / "policy" / "checkpoints" / "small_estimated_dartM",
    # the same recipe (data, settings, training seed 0) without force tokens and with ground-truth
    # force tokens: the bench's `pi05` and `fwbc_gt` rows for this recipe (door test seeds: Cross 52 % and
    # 20 %; docs/benchmark.md)
    "small_none_dartM": _PACKAGE / "policy" / "checkpoints" / "small_none_dartM",
    "small_gt_dartM": _PACKAGE / "policy" / "checkpoints" / "small_gt_dartM",
}


class CheckpointError(ValueError):
    """A checkpoint is missing, incomplete, corrupt, or for another model, robot or feature layout."""


def shipped(name: str) -> Path:
    """The folder of a checkpoint shipped with fwbc, by name (`SHIPPED`)."""
    if name not in SHIPPED:
        raise CheckpointError(f"no shipped checkpoint {name!r}; shipped: {', '.join(SHIPPED)}")
    p = SHIPPED[name]
    if not p.is_dir():
        raise CheckpointError(f"shipped checkpoint {name!r} is missing from the installation ({p})")
    return p


@dataclass
class Checkpoint:
    folder: Path
    config: dict[str, Any]  # the model's own config (meta keys removed)
    tensors: dict[str, Any] | None  # name → torch.Tensor, or None for a tensor-free model
    side: dict[str, Any]  # side-file name → parsed JSON


def save_checkpoint(
    folder: str | os.PathLike,
    model: str,
    config: dict[str, Any],
    tensors: dict[str, Any] | None = None,
    side: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint folder atomically; returns it. `tensors`: name → torch.Tensor."""
    out = Path(folder)
    clash = set(config) & set(_META_KEYS)
    if clash:
        raise ValueError(f"config keys {sorted(clash)} are reserved for the checkpoint's metadata")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    meta = {"model": model, "fwbc_format": FORMAT_VERSION, "robot": ROBOT_ID}
    (tmp / CONFIG).write_text(json.dumps({**meta, **config}, indent=2))
    if tensors is not None:
        from safetensors.torch import save_file

        save_file({k: v.detach().contiguous() for k, v in tensors.items()}, str(tmp / WEIGHTS))
    for name, obj in (side or {}).items():
        (tmp / name).write_text(json.dumps(obj, indent=2))
    old = out.with_name(out.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)
    return out


def _read_json(p: Path) -> Any:
    try:
        return json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{p}: unreadable ({e})") from e


def read_checkpoint(
    folder: str | os.PathLike, model: str, tensors: bool = True, side: tuple[str, ...] = ()
) -> Checkpoint:
    """Read and check a checkpoint folder written by `save_checkpoint` for the model kind `model`."""
    p = Path(folder)
    if not p.is_dir():
        raise CheckpointError(f"{p}: checkpoint folder is missing")
    if not (p / CONFIG).exists():
        raise CheckpointError(f"{p}: not a {model} checkpoint (missing {CONFIG})")
    raw = _read_json(p / CONFIG)
    if not isinstance(raw, dict):
        raise CheckpointError(f"{p / CONFIG}: not a JSON object")
    kind = raw.get("model", raw.get("estimator"))
    if kind != model:
        raise CheckpointError(f"{p}: a {kind!r} checkpoint, not {model!r}")
    fmt = raw.get("fwbc_format", 0)
    if not isinstance(fmt, int) or fmt > FORMAT_VERSION:
        raise CheckpointError(f"{p}: checkpoint format {fmt!r} is newer than this fwbc ({FORMAT_VERSION})")
    robot = raw.get("robot", ROBOT_ID)
    if robot != ROBOT_ID:
        raise CheckpointError(f"{p}: checkpoint for robot {robot!r}, this robot is {ROBOT_ID!r}")
    config = {k: v for k, v in raw.items() if k not in _META_KEYS}
    weights = None
    if tensors:
        if not (p / WEIGHTS).exists():
            raise CheckpointError(f"{p}: not a {model} checkpoint (missing {WEIGHTS})")
        from safetensors.torch import load_file

        try:
            weights = load_file(str(p / WEIGHTS))
        except Exception as e:  # truncated or corrupt file: safetensors raises its own types
            raise CheckpointError(f"{p / WEIGHTS}: unreadable ({e})") from e
    sides = {}
    for name in side:
        if not (p / name).exists():
            raise CheckpointError(f"{p}: not a {model} checkpoint (missing {name})")
        sides[name] = _read_json(p / name)
    return Checkpoint(p, config, weights, sides)


def config_from(cls, config: dict[str, Any], source: str | os.PathLike):
    """Build the frozen config dataclass `cls` from a checkpoint's config; lists become tuples where
    the default is a tuple. Unknown fields (a checkpoint from another version) are an error."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(config) - set(fields))
    if unknown:
        raise CheckpointError(f"{source}: config fields {unknown} unknown to {cls.__name__}")
    kw = {}
    for k, v in config.items():
        default = fields[k].default
        kw[k] = tuple(v) if isinstance(v, list) and isinstance(default, tuple) else v
    try:
        return cls(**kw)
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{source}: bad config for {cls.__name__} ({e})") from e


def load_state_strict(module, tensors: dict[str, Any], source: str | os.PathLike) -> None:
    """Load tensors into a torch module: every key present, no extra key, every shape equal."""
    own = module.state_dict()
    missing, unexpected = sorted(set(own) - set(tensors)), sorted(set(tensors) - set(own))
    if missing or unexpected:
        raise CheckpointError(f"{source}: checkpoint keys do not match (missing {missing}, unexpected {unexpected})")
    bad = [k for k, v in tensors.items() if tuple(v.shape) != tuple(own[k].shape)]
    if bad:
        raise CheckpointError(
            f"{source}: tensor shapes do not match the model for {bad} "
            f"(e.g. {bad[0]}: {tuple(tensors[bad[0]].shape)} vs {tuple(own[bad[0]].shape)})"
        )
    module.load_state_dict({k: v.to(own[k].dtype) for k, v in tensors.items()}, strict=True)
