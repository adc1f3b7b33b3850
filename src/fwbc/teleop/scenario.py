"""The operator of a scripted recording: the scenario's own per-tick command."""

from __future__ import annotations

import numpy as np

from fwbc.control.wbc import WBC
from fwbc.sim.tasks.recording import Recording
from fwbc.teleop.operator import Operator, OperatorOutput


class ScenarioOperator(Operator):
    def __init__(self, task: Recording, wbc: WBC):
        super().__init__(task, wbc)
        task.scenario.setup(task.sim, wbc, np.random.default_rng(task.p.seed + 7919))

    def command(self, t, s, sim) -> OperatorOutput:
        cmd, phase, force = self.task.scenario.command(t, s, sim, self.wbc)
        if t >= self.task.max_seconds - 1.0 / sim.control_hz:
            self.done = True
        return OperatorOutput(cmd, np.asarray(cmd.base_vel_cmd, float).copy(), phase, force)
