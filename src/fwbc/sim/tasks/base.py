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
class Param:
    """A task parameter: value = nominal + U(lo, hi) ("add") or nominal × U(lo, hi) ("mul"), drawn
    per episode from the task's RNG; lo == hi == 0 ("add") or 1 ("mul") is a constant. `limits`
    bounds what an override may set (physically meaningful values)."""

    nominal: float
    lo: float
    hi: float
    unit: str
    doc: str
    limits: tuple[float, float]
    mode: str = "add"

    @property
    def randomised(self) -> bool:
        return self.lo != self.hi

    def range(self) -> tuple[float, float]:
        if self.mode == "mul":
            return (self.nominal * self.lo, self.nominal * self.hi)
        return (self.nominal + self.lo, self.nominal + self.hi)


TEXT_PARAMS = ("sim.profile",)  # parameters whose value is a name (`--sim-profile` writes sim.profile=NAME)


@dataclass(frozen=True)
class Override:
    """`NAME=VALUE` fixes a parameter; `NAME=xK` scales its (drawn) value by K."""

    name: str
    value: float | str  # a string only for the named choices in TEXT_PARAMS
    scale: bool = False

    @classmethod
    def parse(cls, spec: str) -> Override:
        name, sep, val = spec.partition("=")
        if not sep or not name.strip() or not val.strip():
            raise ValueError(f"--task-param {spec!r}: expected NAME=VALUE or NAME=xSCALE")
        val = val.strip()
        if name.strip() in TEXT_PARAMS:
            return cls(name.strip(), val)
        scale = val[:1] in ("x", "×")
        try:
            number = float(val[1:] if scale else val)
        except ValueError:
            raise ValueError(f"--task-param {spec!r}: {val!r} is not a number (or xSCALE)") from None
        if not np.isfinite(number):
            raise ValueError(f"--task-param {spec!r}: the value must be finite")
        return cls(name.strip(), number, scale)


@dataclass(frozen=True)
class TaskParams:
    seed: int = 0
    variant: str = ""  # task-specific (e.g. the wipe stain family)
    overrides: tuple[Override, ...] = ()  # task parameters fixed or rescaled (robustness sweeps)


BASE_START_PARAMS = {
    "base_x_m": Param(0.0, -0.15, 0.15, "m", "start position of the base along the world x axis", (-1.0, 1.0)),
    "base_y_m": Param(0.0, -0.1, 0.1, "m", "start position of the base along the world y axis", (-1.0, 1.0)),
    "base_yaw_rad": Param(0.0, -0.1, 0.1, "rad", "start heading of the base", (-0.6, 0.6)),
}


class Task:
    name = "base"
    text = ""
    stage_names: tuple[str, ...] = ()
    max_seconds = 40.0
    # every parameter the task draws or fixes, by name (docs/tasks.md lists them; `--task-param`)
    PARAMS: dict[str, Param] = BASE_START_PARAMS

    def __init__(self, params: TaskParams):
        self.p = params
        self.rng = np.random.default_rng(params.seed + 104_729)
        self._overrides = {}
        for o in params.overrides:
            if o.name not in self.PARAMS:
                raise ValueError(
                    f"{self.name}: unknown task parameter {o.name!r}; valid: {', '.join(sorted(self.PARAMS))}"
                )
            self._overrides[o.name] = o
        self.values: dict[str, float] = {}  # every parameter as used this episode

    def draw(self, name: str) -> float:
        """The parameter's value this episode: drawn from the RNG when randomised (always, so an
        override does not shift the draws after it), then fixed or rescaled by an override."""
        p = self.PARAMS[name]
        if p.randomised:
            u = float(self.rng.uniform(p.lo, p.hi))
            v = p.nominal * u if p.mode == "mul" else p.nominal + u
        else:
            v = p.nominal
        o = self._overrides.get(name)
        if o is not None:
            v = v * o.value if o.scale else o.value
            lo, hi = p.limits
            if not lo <= v <= hi:
                raise ValueError(
                    f"{self.name}: {name} = {v:g} {p.unit} is outside its limits [{lo:g}, {hi:g}] {p.unit}"
                )
        self.values[name] = v
        return v

    # ---- scene --------------------------------------------------------------------------------
    def world_xml(self) -> str:
        return ""

    def equality_xml(self) -> str:
        return ""

    def base_start(self) -> tuple[float, float, float]:
        """Randomised start pose of the base (x, y, yaw) in the world."""
        return self.draw("base_x_m"), self.draw("base_y_m"), self.draw("base_yaw_rad")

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


def aim_camera(m: mujoco.MjModel, name: str, pos_m, look_at_m, fovy_deg: float) -> None:
    """Move a world camera of the model to `pos_m` (world frame), looking at `look_at_m` with the
    world's z up in the image. MuJoCo cameras look along their −z axis with +y up."""
    pos, forward = np.asarray(pos_m, float), np.asarray(look_at_m, float) - np.asarray(pos_m, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    rot = np.stack([right, np.cross(right, forward), -forward], axis=1)  # columns: camera x, y, z in world
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    cid = m.camera(name).id
    m.cam_pos[cid], m.cam_quat[cid], m.cam_fovy[cid] = pos, quat, fovy_deg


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


# one finger's stroke below which nothing is between the pads: the door's bar (2 cm) holds each finger
# near 10 mm open (measured), the eraser (5–6 cm) and the bottle (6 cm) near 25–30 mm (from their
# widths); fully closed fingers read 0
OBJECT_IN_PADS_MIN_M = 0.003


def grasped(sim: SimRobot, object_geoms: np.ndarray) -> bool:
    """Both finger pads touch the object, and it holds them apart. Without the second condition a
    gripper that closed on air next to the object counts as a grasp once the closed pads both
    touch it (read on learned door rollouts: `benchmarks/door_grasp_probe.py`, docs/policy.md)."""
    if float(sim.data.qpos[sim.grip_qadr]) < OBJECT_IN_PADS_MIN_M:
        return False
    left, right = finger_pad_geoms(sim.model)
    return touching(sim, np.array([left]), object_geoms) and touching(sim, np.array([right]), object_geoms)


def any_finger_touch(sim: SimRobot, object_geoms: np.ndarray) -> bool:
    left, right = finger_pad_geoms(sim.model)
    return touching(sim, np.array([left, right]), object_geoms)
