"""Scripted scenarios for `fwbc sim record` (bare scene, no task): stand, drive, push, payload,
excite, and `wall` (the demo: drive to a wall, reach, push against it).

A scenario builds its scene objects (`world_xml`), sets the episode up after `SimRobot.reset`,
and gives the WBC command for each tick from the proprioception and, being a scripted operator,
privileged sim state. It returns the phase label and the operator's force intent (in B, N).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from fwbc.control.wbc import WBC, WBCCommand
from fwbc.robot.interface import ProprioSample
from fwbc.sim.mjcf_objects import payload_xml, wall_xml
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD, SimRobot

SCENARIOS = ("stand", "drive", "push", "payload", "excite", "wall", "touch")


@dataclass
class ScenarioParams:
    seconds: float
    push_n: float = 50.0
    payload_kg: float = 0.72


class Scenario:
    name = "base"

    def __init__(self, p: ScenarioParams):
        self.p = p

    def world_xml(self) -> str:
        return ""

    def setup(self, sim: SimRobot, wbc: WBC, rng: np.random.Generator) -> None:
        self.rng = rng

    def command(self, t: float, s: ProprioSample, sim: SimRobot, wbc: WBC) -> tuple[WBCCommand, str, np.ndarray]:
        return WBCCommand(arm_q_target=HOME_ARM_Q_RAD), "free", np.zeros(3)

    @property
    def payload_kg(self) -> float:
        return 0.0


class Stand(Scenario):
    name = "stand"


class Drive(Scenario):
    """vx, then ωz, then vy, then a combined twist, each a quarter of the episode."""

    name = "drive"

    def command(self, t, s, sim, wbc):
        q = self.p.seconds / 4
        u = ([0.5, 0, 0], [0, 0, 0.5], [0, 0.3, 0], [0.3, 0, 0.3])[min(int(t / q), 3)]
        ramp = min(1.0, (t % q) / 0.5)  # 0.5 s ramps, as an operator would
        return WBCCommand(base_vel_cmd=np.array(u) * ramp, arm_q_target=HOME_ARM_Q_RAD), "free", np.zeros(3)


class Push(Scenario):
    """An external horizontal push at E, world +x, from 1 s to 1 s before the end."""

    name = "push"

    def command(self, t, s, sim, wbc):
        on = 1.0 <= t < max(1.0, self.p.seconds - 1.0)
        sim.set_ee_push([self.p.push_n if on else 0.0, 0.0, 0.0])
        # the hand is closed, as on a door handle: a negative push_n pushes back like a door closer
        cmd = WBCCommand(arm_q_target=HOME_ARM_Q_RAD, gripper_q_target=0.0)
        return cmd, "contact-hold" if on else "free", np.zeros(3)


class Payload(Scenario):
    """A payload of known mass held in the gripper: static for the first half, then moved."""

    name = "payload"

    def world_xml(self) -> str:
        return payload_xml(self.p.payload_kg)

    @property
    def payload_kg(self) -> float:
        return self.p.payload_kg

    def setup(self, sim, wbc, rng):
        super().setup(sim, wbc, rng)
        place_payload_in_gripper(sim)

    def command(self, t, s, sim, wbc):
        q = HOME_ARM_Q_RAD.copy()
        phase = "contact-hold"
        if t > self.p.seconds / 2:
            w = 2 * np.pi * 0.25
            tt = t - self.p.seconds / 2
            q += np.array([0.4, 0.25, -0.3, 0.3, 0.3, 0.5]) * np.sin(w * tt) * min(1.0, tt)
        return WBCCommand(arm_q_target=q, gripper_q_target=0.0), phase, np.zeros(3)


class Excite(Scenario):
    """Free-motion excitation: finite Fourier series on each arm joint (random, seeded), within
    limits, with the base occasionally driving and the gripper cycling."""

    name = "excite"

    def setup(self, sim, wbc, rng):
        super().setup(sim, wbc, rng)
        self.base_freq_hz = rng.uniform(0.08, 0.15)
        self.coef = rng.normal(0, 1, (6, 5, 2)) / np.arange(1, 6)[None, :, None]
        amp = np.array([1.2, 0.6, 0.7, 1.2, 0.9, 1.5])
        self.scale = amp / np.abs(self.coef).sum(axis=(1, 2))
        self.drive = rng.uniform(-0.3, 0.3, 3) * np.array([1, 0.5, 1])

    def command(self, t, s, sim, wbc):
        w = 2 * np.pi * self.base_freq_hz * np.arange(1, 6)
        sc = np.stack([np.sin(w * t), 1 - np.cos(w * t)], axis=1)  # starts at zero offset
        dq = np.einsum("jkc,kc->j", self.coef, sc) * self.scale
        ramp = min(1.0, t / 1.0)
        lo, hi = wbc.pr.model.lowerPositionLimit[wbc._q_arm], wbc.pr.model.upperPositionLimit[wbc._q_arm]
        q = np.clip(HOME_ARM_Q_RAD + ramp * dq, lo + 0.1, hi - 0.1)
        u = self.drive * (np.sin(2 * np.pi * t / 8.0) > 0.3)
        grip = 0.04 * (0.5 + 0.5 * np.cos(2 * np.pi * t / 3.0))
        return WBCCommand(base_vel_cmd=u, arm_q_target=q, gripper_q_target=grip), "free", np.zeros(3)


class Wall(Scenario):
    """The demo: drive to a wall, reach forward, push against it with a commanded force, release.

    Hybrid position–force: the E target is driven to the wall and the operator's force
    (`push_n` into the wall, along B's x) is added as a Jᵀf feed-forward.
    """

    name = "wall"
    wall_x_m = 2.0
    stop_gap_m = 0.50  # wall distance from the base centre where the base stops

    def world_xml(self) -> str:
        return wall_xml(self.wall_x_m)

    def setup(self, sim, wbc, rng):
        super().setup(sim, wbc, rng)
        self.ee_home = wbc.ee_pose_body(HOME_ARM_Q_RAD)
        self.reach_start = None
        self.push_start = None

    def command(self, t, s, sim, wbc):
        base_x = sim.data.qpos[sim.base_qadr]  # privileged: the scripted operator sees the scene
        gap = self.wall_x_m - base_x
        secs = self.p.seconds
        pos = self.ee_home.translation.copy()
        quat = np.array([1.0, 0.0, 0.0, 0.0])
        f_b = np.zeros(3)
        u = np.zeros(3)
        phase = "free"
        if self.reach_start is None:
            u[0] = float(np.clip(0.8 * (gap - self.stop_gap_m), 0.0, 0.4))
            if gap - self.stop_gap_m < 0.01 or t > 0.5 * secs:
                self.reach_start = t
        else:
            tr = t - self.reach_start
            wall_in_b = gap
            reach_x = min(self.ee_home.translation[0] + 0.15 * tr, wall_in_b - 0.003)
            pos = np.array([reach_x, 0.0, 0.15])
            touching = sim.ground_truth().contact
            if touching and self.push_start is None:
                self.push_start = t
            if self.push_start is not None:
                tp = t - self.push_start
                end = secs - 1.5
                if t < end:
                    f_b = np.array([self.p.push_n * min(1.0, tp / 0.5), 0.0, 0.0])
                    phase = "contact-hold" if tp > 0.5 else "transition"
                else:
                    pos[0] = wall_in_b - 0.10
                    phase = "release"
            elif touching:
                phase = "touch"
        tau_ff = wbc.ee_force_to_torque(s.arm_q, f_b)
        cmd = WBCCommand(base_vel_cmd=u, ee_target_body=(pos, quat), arm_tau_ff=tau_ff)
        return cmd, phase, f_b


class Touch(Scenario):
    """Brief touch events: the hand taps a wall in front of the standing robot at varied heights,
    lateral offsets, pressing forces (2–15 N) and durations (0.15–0.6 s)."""

    name = "touch"
    period_s = 2.0

    def world_xml(self) -> str:
        self.wall_x = 0.52 + 0.12
        return wall_xml(self.wall_x)

    def setup(self, sim, wbc, rng):
        super().setup(sim, wbc, rng)
        n = int(self.p.seconds / self.period_s) + 1
        self.events = [
            dict(
                y=rng.uniform(-0.12, 0.12), z=rng.uniform(0.08, 0.28), f=rng.uniform(2, 15), hold=rng.uniform(0.15, 0.6)
            )
            for _ in range(n)
        ]
        self.contact_t: float | None = None

    def command(self, t, s, sim, wbc):
        i = int(t / self.period_s)
        ev = self.events[min(i, len(self.events) - 1)]
        tc = t - i * self.period_s
        wall_b = self.wall_x - sim.data.qpos[sim.base_qadr]
        phase, f_b = "free", np.zeros(3)
        x = wall_b - 0.12
        touching = sim.ground_truth().contact
        if tc < 0.3:
            self.contact_t = None
        elif self.contact_t is None:
            x = min(wall_b - 0.12 + 0.25 * (tc - 0.3), wall_b + 0.01)
            if touching:
                self.contact_t = t
        if self.contact_t is not None:
            if t - self.contact_t < ev["hold"]:
                x, f_b, phase = wall_b + 0.002, np.array([ev["f"], 0.0, 0.0]), "touch"
            else:
                x, phase = wall_b - 0.10, "release" if touching else "free"
        pos = np.array([x, ev["y"], ev["z"]])
        cmd = WBCCommand(
            ee_target_body=(pos, np.array([1.0, 0, 0, 0])), arm_tau_ff=wbc.ee_force_to_torque(s.arm_q, f_b)
        )
        return cmd, phase, f_b


def place_payload_in_gripper(sim: SimRobot) -> None:
    """Put the payload body between the fingers and close them on it (no initial penetration)."""
    m, d = sim.model, sim.data
    jid = m.joint("payload_free").id
    qa = m.jnt_qposadr[jid]
    hand = m.body("arm_link6").id
    half_w = float(m.geom_size[m.geom("payload_geom").id][1])
    pad_centre_local = np.array([sim.cfg.figures.arm.ee_offset_m - 0.025, 0.0, 0.0])
    d.qpos[sim.grip_qadr] = d.qpos[sim.grip_r_qadr] = half_w
    mujoco.mj_kinematics(m, d)
    d.qpos[qa : qa + 3] = d.xpos[hand] + d.xmat[hand].reshape(3, 3) @ pad_centre_local
    d.qpos[qa + 3 : qa + 7] = d.xquat[hand]
    mujoco.mj_forward(m, d)


SCENARIO_CLASSES = {c.name: c for c in (Stand, Drive, Push, Payload, Excite, Wall, Touch)}


def make_scenario(name: str, params: ScenarioParams) -> Scenario:
    if name not in SCENARIO_CLASSES:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    if not (np.isfinite(params.seconds) and params.seconds > 0):
        raise ValueError(f"--seconds must be a positive number, got {params.seconds}")
    if not np.isfinite(params.push_n):
        raise ValueError(f"--push-n must be finite, got {params.push_n}")
    if not (np.isfinite(params.payload_kg) and 0 <= params.payload_kg <= 3.0):
        raise ValueError(f"--payload-kg must be within [0, 3] kg, got {params.payload_kg}")
    return SCENARIO_CLASSES[name](params)
