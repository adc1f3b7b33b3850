"""Bottle pick-and-place on a table: Approach, Pick, Move, Place, Leave."""

from __future__ import annotations

import numpy as np

from fwbc.robot.mjcf import WORLD_GEOM
from fwbc.sim.tasks.base import BASE_START_PARAMS, Param, Task, any_finger_touch, geoms_of_body, grasped, world_to_base


class PickPlace(Task):
    name = "pick_place"
    text = "pick up the bottle and place it on the marked spot"
    stage_names = ("Approach", "Pick", "Move", "Place", "Leave")
    max_seconds = 40.0
    # thresholds (docs/tasks.md)
    table_top_m = 0.40
    bottle_radius_m = 0.03
    bottle_half_height_m = 0.09
    bottle_mass_kg = 0.30
    reach_x_m = (0.35, 0.75)  # bottle in B, x, for Approach
    reach_y_m = 0.15
    lifted_m = 0.02  # bottle bottom above the table for Pick
    target_tol_m = 0.05  # xy distance to the spot for Move / Place
    resting_tol_m = 0.006
    upright_cos = float(np.cos(np.radians(15)))
    leave_dist_m = 0.20  # E away from the bottle for Leave

    PARAMS = {
        "table_x_m": Param(1.30, -0.10, 0.10, "m", "table centre along world x", (0.9, 1.8)),
        "bottle_dx_m": Param(
            0.0, -0.02, 0.02, "m", "bottle start x relative to 0.27 m before the table centre", (-0.1, 0.1)
        ),
        "bottle_y_m": Param(0.0, -0.20, 0.0, "m", "bottle start along world y", (-0.4, 0.2)),
        "target_dx_m": Param(0.0, -0.03, 0.03, "m", "place spot x relative to the bottle start", (-0.1, 0.1)),
        "target_dy_m": Param(0.0, 0.24, 0.32, "m", "place spot y relative to the bottle start", (0.1, 0.45)),
        "bottle_mass_kg": Param(bottle_mass_kg, 0, 0, "kg", "bottle mass", (0.02, 2.0)),
        **BASE_START_PARAMS,
    }

    def __init__(self, params):
        super().__init__(params)
        self.table_x = self.draw("table_x_m")
        self.bottle_xy0 = np.array([self.table_x - 0.27 + self.draw("bottle_dx_m"), self.draw("bottle_y_m")])
        self.target_xy = self.bottle_xy0 + np.array([self.draw("target_dx_m"), self.draw("target_dy_m")])
        self.bottle_mass_kg = self.draw("bottle_mass_kg")

    def world_xml(self) -> str:
        h = self.table_top_m
        bx, by = self.bottle_xy0
        r, hh = self.bottle_radius_m, self.bottle_half_height_m
        m = self.bottle_mass_kg
        ixx = m * (3 * r * r + (2 * hh) ** 2) / 12
        izz = m * r * r / 2
        tx, ty = self.target_xy
        return f"""
    <body name="table" pos="{self.table_x} 0.1 {h / 2}">
      <geom name="table_top" type="box" size="0.35 0.6 {h / 2}" {WORLD_GEOM} rgba="0.55 0.4 0.25 1"/>
    </body>
    <geom name="target_spot" type="cylinder" pos="{tx} {ty} {h + 0.0005}" size="0.045 0.0005" contype="0" conaffinity="0" rgba="0.1 0.8 0.2 1"/>
    <body name="bottle" pos="{bx} {by} {h + hh + 0.001}">
      <freejoint name="bottle_free"/>
      <inertial pos="0 0 0" mass="{m}" diaginertia="{ixx:.6g} {ixx:.6g} {izz:.6g}"/>
      <geom name="bottle_geom" type="cylinder" size="{r} {hh}" {WORLD_GEOM} friction="1.0 0.02 0.001"
            rgba="0.2 0.6 0.9 1"/>
    </body>"""

    def setup(self, sim) -> None:
        super().setup(sim)
        self.bottle_body = sim.model.body("bottle").id
        self.bottle_geoms = geoms_of_body(sim.model, "bottle")

    def bottle_pos(self) -> np.ndarray:
        return self.sim.data.xpos[self.bottle_body].copy()

    def bottle_up_cos(self) -> float:
        return float(self.sim.data.xmat[self.bottle_body].reshape(3, 3)[2, 2])

    def stage_conditions(self, sim) -> np.ndarray:
        p = self.bottle_pos()
        p_b = world_to_base(sim, p)
        base_speed = float(np.linalg.norm(sim.data.qvel[0:2]))
        bottom = p[2] - self.bottle_half_height_m
        on_spot = np.linalg.norm(p[:2] - self.target_xy) < self.target_tol_m
        held = grasped(sim, self.bottle_geoms)
        lifted = bottom > self.table_top_m + self.lifted_m
        resting = abs(bottom - self.table_top_m) < self.resting_tol_m and self.bottle_up_cos() > self.upright_cos
        ee = sim.data.site_xpos[sim.ee_site]
        return np.array(
            [
                self.reach_x_m[0] < p_b[0] < self.reach_x_m[1] and abs(p_b[1]) < self.reach_y_m and base_speed < 0.05,
                held and lifted,
                held and lifted and on_spot,
                resting and on_spot and not any_finger_touch(sim, self.bottle_geoms),
                resting and on_spot and np.linalg.norm(ee - p) > self.leave_dist_m,
            ]
        )
