"""The one checkpoint format: round trip, atomic replace, and a clear `CheckpointError` for every
way a checkpoint can be wrong; every shipped checkpoint is in the registry and loads."""

import json
from dataclasses import dataclass

import pytest
import torch
from torch import nn

from fwbc.data.checkpoint import (
    SHIPPED,
    CheckpointError,
    config_from,
    load_state_strict,
    read_checkpoint,
    save_checkpoint,
    shipped,
)


@dataclass(frozen=True)
class Cfg:
    hidden: int = 4
    limits: tuple[float, float] = (0.1, 0.2)


def _save(tmp_path, **kw):
    net = nn.Linear(3, Cfg().hidden)
    return save_checkpoint(tmp_path / "ck", "toy", {"hidden": 4, "limits": (0.1, 0.2)}, net.state_dict(), **kw), net


def test_round_trip_and_atomic_replace(tmp_path):
    path, net = _save(tmp_path, side={"stats.json": {"mean": [1.0, 2.0]}})
    ck = read_checkpoint(path, "toy", side=("stats.json",))
    cfg = config_from(Cfg, ck.config, path)
    assert cfg == Cfg()  # lists come back as the dataclass's tuples
    again = nn.Linear(3, cfg.hidden)
    load_state_strict(again, ck.tensors, path)
    assert torch.equal(again.weight, net.weight)
    assert ck.side["stats.json"] == {"mean": [1.0, 2.0]}
    raw = json.loads((path / "config.json").read_text())
    assert raw["model"] == "toy" and raw["fwbc_format"] == 1 and raw["robot"] == "fwbc_m20_arm_sim"
    save_checkpoint(path, "toy", {"hidden": 4}, nn.Linear(3, 4).state_dict())  # replace in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ck"]  # no .tmp / .old left behind
    with pytest.raises(ValueError, match="reserved"):
        save_checkpoint(tmp_path / "x", "toy", {"model": "other"})


def _edit_config(path, **changes):
    raw = json.loads((path / "config.json").read_text())
    raw.update(changes)
    (path / "config.json").write_text(json.dumps(raw))


@pytest.mark.parametrize(
    "breakage, message",
    [
        (lambda p: None, None),
        (lambda p: _edit_config(p, model="other"), "'other' checkpoint, not 'toy'"),
        (lambda p: _edit_config(p, fwbc_format=99), "newer"),
        (lambda p: _edit_config(p, robot="another_robot"), "another_robot"),
        (lambda p: (p / "model.safetensors").unlink(), "missing model.safetensors"),
        (lambda p: (p / "config.json").write_text("{trunc"), "unreadable"),
        (lambda p: (p / "model.safetensors").write_bytes((p / "model.safetensors").read_bytes()[:40]), "unreadable"),
    ],
)
def test_a_broken_checkpoint_is_refused_with_a_clear_error(tmp_path, breakage, message):
    path, _ = _save(tmp_path)
    breakage(path)
    if message is None:
        read_checkpoint(path, "toy")
        return
    with pytest.raises(CheckpointError, match=message):
        read_checkpoint(path, "toy")


def test_config_and_tensors_must_match_the_model(tmp_path):
    path, _ = _save(tmp_path)
    ck = read_checkpoint(path, "toy")
    with pytest.raises(CheckpointError, match="unknown to Cfg"):
        config_from(Cfg, {**ck.config, "dropout": 0.1}, path)
    with pytest.raises(CheckpointError, match="keys do not match"):
        load_state_strict(nn.Sequential(nn.Linear(3, 4)), ck.tensors, path)
    with pytest.raises(CheckpointError, match="shapes do not match"):
        load_state_strict(nn.Linear(3, 5), ck.tensors, path)
    with pytest.raises(CheckpointError, match="folder is missing"):
        read_checkpoint(tmp_path / "nothing", "toy")


def test_every_shipped_checkpoint_is_registered_and_loads():
    from fwbc.compensation.generator import Generator
    from fwbc.estimation.gmo_si import GMOSI
    from fwbc.estimation.hsr_force import HSRForce
    from fwbc.policy.train import load_policy

    loaders = {"hsr_force": HSRForce.load, "gmo_si": GMOSI.load, "generator": Generator.load}
    for name in SHIPPED:
        folder = shipped(name)
        loaded = loaders[name](folder) if name in loaders else load_policy(name)
        assert loaded is not None
    with pytest.raises(CheckpointError, match="no shipped checkpoint 'bogus'"):
        shipped("bogus")
