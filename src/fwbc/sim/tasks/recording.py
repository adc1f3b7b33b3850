"""A scripted recording (free motion, calibration payload, touch, the demo wall, …) as a task
without stages, so that recordings run through the same loop as the manipulation tasks."""

from __future__ import annotations

import numpy as np

from fwbc.sim.scenarios import ScenarioParams, make_scenario
from fwbc.sim.tasks.base import Task, TaskParams

TEXTS = {
    "excite": "move the arm freely",
    "touch": "touch the wall briefly",
    "wall": "drive to the wall and push it",
    "stand": "stand still",
    "drive": "drive around",
    "push": "hold still while pushed",
}


class Recording(Task):
    """A scenario wrapped as a task (stage stays 0). `name` is the dataset's task name
    (the payload scenario is recorded as `calib`)."""

    stage_names = ("-", "-", "-", "-", "-")

    def __init__(
        self, params: TaskParams, scenario: str, seconds: float, payload_kg: float = 0.0, push_n: float = 50.0
    ):
        super().__init__(params)
        self.name = {"payload": "calib"}.get(scenario, scenario)
        self.scenario = make_scenario(scenario, ScenarioParams(seconds=seconds, payload_kg=payload_kg, push_n=push_n))
        self.max_seconds = seconds
        self.text = f"hold the {payload_kg:g} kg payload" if self.name == "calib" else TEXTS.get(self.name, self.name)

    def world_xml(self) -> str:
        return self.scenario.world_xml()

    def base_start(self):
        return (0.0, 0.0, 0.0)

    def stage_conditions(self, sim) -> np.ndarray:
        return np.zeros(5, dtype=bool)

    @property
    def payload_kg(self) -> float:
        return self.scenario.payload_kg
