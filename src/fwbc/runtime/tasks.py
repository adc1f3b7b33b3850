"""Task names → (task, scripted operator): the one registry `collect`, `rollout` and the env use."""

from __future__ import annotations

from fwbc.sim.tasks.base import Task, TaskParams
from fwbc.sim.tasks.door import Door, DoorNoCloser
from fwbc.sim.tasks.pick_place import PickPlace
from fwbc.sim.tasks.recording import Recording
from fwbc.sim.tasks.wipe import Wipe
from fwbc.teleop.door import DoorOperator
from fwbc.teleop.operator import Operator
from fwbc.teleop.pick_place import PickPlaceOperator
from fwbc.teleop.scenario import ScenarioOperator
from fwbc.teleop.wipe import WipeOperator

TASKS = ("door", "door_no_closer", "wipe", "pick_place", "excite", "calib", "touch")
MANIPULATION_TASKS = ("door", "door_no_closer", "wipe", "pick_place")


def make_task(name: str, seed: int, episode: int = 0, variant: str = "") -> tuple[Task, type[Operator]]:
    p = TaskParams(seed=seed, variant=variant)
    if name == "pick_place":
        return PickPlace(p), PickPlaceOperator
    if name == "wipe":
        return Wipe(TaskParams(seed=seed, variant=variant or "id")), WipeOperator
    if name == "door":
        return Door(p), DoorOperator
    if name == "door_no_closer":
        return DoorNoCloser(p), DoorOperator
    if name == "excite":
        return Recording(p, "excite", 20.0), ScenarioOperator
    if name == "calib":  # the paper's 0.36 / 0.72 kg alternating, or any mass given as the variant
        mass = float(variant) if variant else (0.36, 0.72)[episode % 2]
        return Recording(p, "payload", 12.0, payload_kg=mass), ScenarioOperator
    if name == "touch":
        return Recording(p, "touch", 12.0), ScenarioOperator
    raise ValueError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
