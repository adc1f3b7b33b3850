"""Contact-rich tasks: scene objects, randomised initial conditions, per-tick task physics and the
paper's five sequential stages, computed from sim state at every tick.

A task's `stage_conditions(sim)` returns the five stage conditions as they hold *now*; the
`StageTracker` latches them in order, so `stage` = how many of the five are completed so far
(stage k counts only once stages 1..k−1 have). Thresholds are class attributes, documented in
docs/tasks.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from fwbc.sim.robot_sim import SimRobot

N_STAGES = 5


@dataclass(frozen=True)
class TaskParams:
    seed: int = 0
    variant: str = ""  # task-specific (e.g. the wipe stain family)


class Task:
    name = "base"
    text = ""
    stage_names: tuple[str, ...] = ()
    max_seconds = 40.0

    def __init__(self, params: TaskParams):
        self.p = params
        self.rng = np.random.default_rng(params.seed + 104_729)

    # ---- scene --------------------------------------------------------------------------------
    def world_xml(self) -> str:
        return ""

    def equality_xml(self) -> str:
        return ""

    def base_start(self) -> tuple[float, float, float]:
        """Randomised start pose of the base (x, y, yaw) in the world."""
        r = self.rng
        return float(r.uniform(-0.15, 0.15)), float(r.uniform(-0.1, 0.1)), float(r.uniform(-0.1, 0.1))

    def setup(self, sim: SimRobot) -> None:
        """Called after `SimRobot.reset`: bind ids, randomise object poses."""
        self.sim = sim

    def step_physics(self, sim: SimRobot) -> None:
        """Task physics evaluated once per 200 Hz tick (latches, closers, dirt removal)."""

    # ---- stages -------------------------------------------------------------------------------
    def stage_conditions(self, sim: SimRobot) -> np.ndarray:
        raise NotImplementedError

    def metrics(self) -> dict:
        return {}


class StageTracker:
    def __init__(self) -> None:
        self.completed = 0

    def update(self, conditions: np.ndarray) -> int:
        while self.completed < N_STAGES and conditions[self.completed]:
            self.completed += 1
        return self.completed


# ---- privileged sim helpers shared by tasks and the scripted operator ---------------------------
def base_pose(sim: SimRobot) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), rotation (3, 3)) of B in the world."""
    b = sim.data.xpos[1].copy(), sim.data.xmat[1].reshape(3, 3).copy()
    return b


def world_to_base(sim: SimRobot, p_world: np.ndarray) -> np.ndarray:
    pos, rot = base_pose(sim)
    return rot.T @ (np.asarray(p_world) - pos)


def yaw_of(rot: np.ndarray) -> float:
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


def geoms_of_body(m: mujoco.MjModel, body: str) -> np.ndarray:
    return np.flatnonzero(m.geom_bodyid == m.body(body).id)


def touching(sim: SimRobot, geoms_a: np.ndarray, geoms_b: np.ndarray) -> bool:
    d = sim.data
    n = d.ncon
    if not n:
        return False
    g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
    a1, a2 = np.isin(g1, geoms_a), np.isin(g2, geoms_a)
    b1, b2 = np.isin(g1, geoms_b), np.isin(g2, geoms_b)
    return bool(np.any((a1 & b2) | (a2 & b1)))


def normal_force(sim: SimRobot, geoms_a: np.ndarray, geoms_b: np.ndarray) -> float:
    """Sum of contact normal forces between two geom sets (N)."""
    d, m = sim.data, sim.model
    n = d.ncon
    total = 0.0
    if not n:
        return 0.0
    g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
    sel = (np.isin(g1, geoms_a) & np.isin(g2, geoms_b)) | (np.isin(g2, geoms_a) & np.isin(g1, geoms_b))
    f6 = np.zeros(6)
    for i in np.flatnonzero(sel):
        mujoco.mj_contactForce(m, d, int(i), f6)
        total += f6[0]
    return total


FINGER_PADS = ("finger_left_pad", "finger_right_pad")


def finger_pad_geoms(m: mujoco.MjModel) -> tuple[int, int]:
    return m.geom(FINGER_PADS[0]).id, m.geom(FINGER_PADS[1]).id


def grasped(sim: SimRobot, object_geoms: np.ndarray) -> bool:
    """Both finger pads touch the object."""
    left, right = finger_pad_geoms(sim.model)
    return touching(sim, np.array([left]), object_geoms) and touching(sim, np.array([right]), object_geoms)


def any_finger_touch(sim: SimRobot, object_geoms: np.ndarray) -> bool:
    left, right = finger_pad_geoms(sim.model)
    return touching(sim, np.array([left, right]), object_geoms)
