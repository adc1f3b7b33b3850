"""Door opening with a door closer: Approach, Grasp, Manipulate, Push, Cross.

A push door in a wall. The hinge has a preloaded closer (joint stiffness with a negative
`springref`: ≈ 40–55 N at the handle over the opening range) and, like a hydraulic closer's
back-check, damping that acts only while the door closes. The door stop is the hinge's lower
limit (θ = 0). The closer's stiffness is drawn per episode (±15 %). A lever handle, spring-returned
hard enough that the latch needs ≈ 25 N at the grasp (`lever_k_nm_per_rad`), must be pressed past
`latch_release_rad` to release the latch, an equality constraint that holds the hinge at 0 while active; it re-engages
when the door is back at the stop with the handle up. `door_no_closer` has no spring and no
back-check. The Push stage needs the door held open by the hand past `push_angle_rad` (1.1 rad), which the arm
can reach only while the base advances into the doorway under the closer's load (a door rammed open by
the body after the hand let go does not count).
"""

from __future__ import annotations

import numpy as np

from fwbc.robot.mjcf import WORLD_GEOM
from fwbc.sim.tasks.base import BASE_START_PARAMS, Param, Task, geoms_of_body, grasped, yaw_of


class Door(Task):
    name = "door"
    text = "open the door and drive through it"
    stage_names = ("Approach", "Grasp", "Manipulate", "Push", "Cross")
    max_seconds = 40.0
    # geometry (world; the wall's robot-facing plane is at x = wall_x)
    wall_thickness_m = 0.06
    opening_half_width_m = 0.47
    leaf_width_m = 0.86
    leaf_mass_kg = 8.0
    handle_height_m = 0.68
    handle_pivot_from_edge_m = 0.09  # pivot distance from the leaf's free edge
    handle_bar_m = 0.12
    handle_standoff_m = 0.05  # pivot in front of the leaf face
    # closer: τ = −k (θ − θ_ref); back-check damping while closing
    closer_k_nm_per_rad = 12.0  # nominal; × U(1 ± closer_k_spread) per episode
    closer_k_spread = 0.15
    lever_k_nm_per_rad = 3.5
    lever_ref_rad = -0.15
    closer_ref_rad = -2.6
    backcheck_nms = 120.0
    # stage thresholds (docs/tasks.md)
    approach_dist_m = 0.70  # base centre to the wall plane
    approach_y_m = 0.25
    latch_release_rad = 0.35
    push_angle_rad = 1.1
    cross_margin_m = 0.45  # base centre beyond the wall's far face
    closer = True
    PARAMS = {
        "wall_x_m": Param(1.60, -0.05, 0.05, "m", "the wall's robot-facing plane along world x", (1.3, 2.2)),
        "closer_k_nm_per_rad": Param(
            closer_k_nm_per_rad,
            1 - closer_k_spread,
            1 + closer_k_spread,
            "N·m/rad",
            "door closer stiffness (preload at the stop ≈ 2.6 rad × k)",
            (0.0, 60.0),
            "mul",
        ),
        "lever_k_nm_per_rad": Param(
            lever_k_nm_per_rad, 0, 0, "N·m/rad", "handle lever spring (latch release)", (0.2, 20)
        ),
        "backcheck_nms": Param(backcheck_nms, 0, 0, "N·m·s/rad", "back-check damping while the door closes", (0, 1000)),
        "handle_height_m": Param(handle_height_m, 0, 0, "m", "lever pivot height above the floor", (0.5, 0.9)),
        "leaf_mass_kg": Param(leaf_mass_kg, 0, 0, "kg", "door leaf mass", (1.0, 40.0)),
        # the demonstrator's, not the world's: > 0 scatters where its base stops for the grasp (teleop/door.py)
        "grasp_scatter_m": Param(
            0.0, 0, 0, "m", "operator's grasp stop scattered within ± this in x and y (0: its standoff)", (0.0, 0.08)
        ),
        "grasp_guarded": Param(
            0.0,
            0,
            0,
            "flag",
            "1: the operator's reach advances until the palm meets the bar, then closes (0: timed)",
            (0.0, 1.0),
        ),
        **BASE_START_PARAMS,
        "base_y_m": Param(0.0, -0.35, -0.15, "m", "start position of the base along world y", (-1.0, 1.0)),
    }

    def __init__(self, params):
        super().__init__(params)
        self.wall_x = self.draw("wall_x_m")
        self.hinge_xy = np.array([self.wall_x + self.wall_thickness_m * 0.75, 0.45])
        self.closer_k = self.draw("closer_k_nm_per_rad")
        for name in (
            "lever_k_nm_per_rad",
            "backcheck_nms",
            "handle_height_m",
            "leaf_mass_kg",
            "grasp_scatter_m",
            "grasp_guarded",
        ):
            setattr(self, name, self.draw(name))

    def world_xml(self) -> str:
        wx, t = self.wall_x, self.wall_thickness_m
        hw = self.opening_half_width_m
        lw, lm = self.leaf_width_m, self.leaf_mass_kg
        hx, hy = self.hinge_xy
        ixx = lm * (lw**2 + 1.3**2) / 12
        izz = lm * lw**2 / 12
        k = self.closer_k if self.closer else 0.0
        ref = self.closer_ref_rad if self.closer else 0.0
        piv_y = -lw + self.handle_pivot_from_edge_m
        piv_x = -0.015 - self.handle_standoff_m
        bar = self.handle_bar_m
        return f"""
    <geom name="wall_left" type="box" pos="{wx + t / 2} {(hw + 2.5) / 2} 0.7" size="{t / 2} {(2.5 - hw) / 2} 0.7" {WORLD_GEOM} rgba="0.85 0.85 0.8 1"/>
    <geom name="wall_right" type="box" pos="{wx + t / 2} {-(hw + 2.5) / 2} 0.7" size="{t / 2} {(2.5 - hw) / 2} 0.7" {WORLD_GEOM} rgba="0.85 0.85 0.8 1"/>
    <body name="door" pos="{hx} {hy} 0">
      <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.8" stiffness="{k}" springref="{ref}" damping="1.0" armature="0.05"/>
      <inertial pos="0 {-lw / 2} 0.7" mass="{lm}" diaginertia="{ixx:.5g} {ixx:.5g} {izz:.5g}"/>
      <geom name="door_leaf" type="box" pos="0 {-lw / 2 - 0.01} 0.70" size="0.015 {lw / 2} 0.65" {WORLD_GEOM} rgba="0.6 0.45 0.3 1"/>
      <geom name="handle_rose" type="cylinder" pos="{piv_x / 2 - 0.0075} {piv_y} {self.handle_height_m}" size="0.02 {abs(piv_x) / 2 - 0.0075}" euler="0 1.5708 0" contype="0" conaffinity="0" rgba="0.7 0.7 0.7 1"/>
      <body name="handle" pos="{piv_x} {piv_y} {self.handle_height_m}">
        <joint name="handle_lever" type="hinge" axis="-1 0 0" range="0 0.7" stiffness="{self.lever_k_nm_per_rad}" springref="{self.lever_ref_rad}" damping="0.05"/>
        <inertial pos="0 {bar / 2} 0" mass="0.2" diaginertia="0.0003 0.00002 0.0003"/>
        <geom name="handle_bar" type="capsule" fromto="0 0 0 0 {bar} 0" size="0.011" {WORLD_GEOM} friction="1.2 0.02 0.001" rgba="0.75 0.75 0.78 1"/>
      </body>
    </body>"""

    def equality_xml(self) -> str:
        return '<joint name="latch" joint1="door_hinge" polycoef="0 0 0 0 0"/>'

    def setup(self, sim) -> None:
        super().setup(sim)
        m = sim.model
        self.hinge_q = m.jnt_qposadr[m.joint("door_hinge").id]
        self.hinge_d = m.jnt_dofadr[m.joint("door_hinge").id]
        self.lever_q = m.jnt_qposadr[m.joint("handle_lever").id]
        self.latch_eq = m.equality("latch").id
        self.handle_geoms = geoms_of_body(m, "handle")
        self.handle_body = m.body("handle").id
        sim.data.eq_active[self.latch_eq] = 1

    # ---- state
    def door_angle(self) -> float:
        return float(self.sim.data.qpos[self.hinge_q])

    def lever_angle(self) -> float:
        return float(self.sim.data.qpos[self.lever_q])

    def latched(self) -> bool:
        return bool(self.sim.data.eq_active[self.latch_eq])

    def handle_point_world(self, along_bar_m: float, lever_rad: float | None = None, door_rad: float | None = None):
        """World point on the handle bar at `along_bar_m` from the pivot, for given angles."""
        lever = self.lever_angle() if lever_rad is None else lever_rad
        door = self.door_angle() if door_rad is None else door_rad
        piv = np.array(
            [-0.015 - self.handle_standoff_m, -self.leaf_width_m + self.handle_pivot_from_edge_m, self.handle_height_m]
        )
        local = piv + np.array([0.0, along_bar_m * np.cos(lever), -along_bar_m * np.sin(lever)])
        c, s = np.cos(door), np.sin(door)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        return np.array([*self.hinge_xy, 0.0]) + rot @ local

    def step_physics(self, sim) -> None:
        d = sim.data
        theta, dtheta = d.qpos[self.hinge_q], d.qvel[self.hinge_d]
        if self.latched():
            if self.lever_angle() > self.latch_release_rad:
                d.eq_active[self.latch_eq] = 0
        elif theta < 0.01 and self.lever_angle() < 0.1:
            d.eq_active[self.latch_eq] = 1
        # hydraulic back-check: resists closing only
        d.qfrc_applied[self.hinge_d] = -self.backcheck_nms * dtheta if (self.closer and dtheta < 0) else 0.0

    def stage_conditions(self, sim) -> np.ndarray:
        base = sim.data.xpos[1]
        yaw = yaw_of(sim.data.xmat[1].reshape(3, 3))
        speed = float(np.linalg.norm(sim.data.qvel[0:2]))
        near = (
            0 < self.wall_x - base[0] < self.approach_dist_m
            and abs(base[1] - self.handle_point_world(0.06)[1]) < self.approach_y_m
            and abs(yaw) < 0.3
            and speed < 0.05
        )
        held = grasped(sim, self.handle_geoms)
        return np.array(
            [
                near,
                held,
                held and self.lever_angle() > self.latch_release_rad and not self.latched(),
                held and self.door_angle() > self.push_angle_rad,  # the arm holds it, not the body
                base[0] > self.wall_x + self.wall_thickness_m + self.cross_margin_m,
            ]
        )

    def metrics(self) -> dict:
        return {"door_angle_rad": self.door_angle(), "closer_k_nm_per_rad": self.closer_k if self.closer else 0.0}


class DoorNoCloser(Door):
    name = "door_no_closer"
    closer = False
