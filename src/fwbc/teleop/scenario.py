"""The operator of a scripted recording (excite, calib, touch): the scenario's own per-tick
command at 200 Hz. These are estimator recordings (system-identification excitation, payloads,
touches), not demonstrations: no policy is trained on their actions (docs/dataset.md)."""

from __future__ import annotations

import numpy as np

from fwbc.control.wbc import WBC
from fwbc.sim.tasks.recording import Recording


class ScenarioOperator:
    rate = "tick"  # acts at 200 Hz (`ScenarioActor`), unlike the task operators

    def __init__(self, task: Recording, wbc: WBC, force: bool = True):
        self.task, self.wbc, self.done = task, wbc, False
        task.scenario.setup(task.sim, wbc, np.random.default_rng(task.p.seed + 7919))

    def command(self, t, s, sim):
        """(WBCCommand, phase, force intent (3,) N in B) of this tick."""
        cmd, phase, force = self.task.scenario.command(t, s, sim, self.wbc)
        if t >= self.task.max_seconds - 1.0 / sim.control_hz:
            self.done = True
        return cmd, phase, np.asarray(force, float)
