"""Whiteboard wiping: Approach, Pick (eraser), Wiping, Place, Leave.

Dirt lives on a 2 cm grid over the board. It is removed only where the eraser presses while
sliding: in each tick, every cell under the eraser–board contact patch loses dirt at a rate
k · F_n · v (F_n the eraser's total normal force on the board, v its sliding speed), and only
inside the normal-force window `min_normal_force_n` ≤ F_n ≤ `max_normal_force_n` with
v ≥ `min_slide_speed_mps` — too light and the dirt stays; pressing harder than the window for
`excess_limit_s` in a row marks the board (the eraser skids and smears), and the Wiping stage can no
longer succeed. The board's distance (±5 cm) and its lean about the horizontal axis (±5°) are drawn
per episode — beyond what 96 px cameras resolve — so the right force needs a force sense. Stain patterns come from two families: `id` (in-domain: one or two rectangular
blobs in the central region) and `ood` (out-of-domain: a diagonal stroke, or scattered spots
near the edges); `eval` draws them 1:2 (id:ood) from the seed.
"""

from __future__ import annotations

import numpy as np

from fwbc.robot.mjcf import WORLD_GEOM
from fwbc.sim.tasks.base import (
    BASE_START_PARAMS,
    Param,
    Task,
    aim_camera,
    any_finger_touch,
    geoms_of_body,
    grasped,
    world_to_base,
)

CELL_M = 0.02
VIS_CELL_M = 0.04


class Wipe(Task):
    name = "wipe"
    text = "pick up the eraser, wipe the stains off the whiteboard, and put the eraser back"
    stage_names = ("Approach", "Pick", "Wiping", "Place", "Leave")
    max_seconds = 75.0
    board_y_m = (-0.45, 0.45)
    board_z_m = (0.45, 1.00)
    table_top_m = 0.40
    eraser_half_m = (0.03, 0.025, 0.03)  # held against the palm, 1 cm proud of the fingertips
    eraser_mass_kg = 0.12
    removal_per_n_m = 1.6  # k: dirt *= exp(−k F_n v dt)
    min_normal_force_n = 8.0
    max_normal_force_n = 35.0
    excess_limit_s = 1.0
    nominal_board_x_m = 1.25  # what the operator assumes (the cameras cannot resolve the ±5 cm)
    force_filter_s = 0.1  # time constant of `fn_felt_n`, the force a teleoperator feels (haptics)
    board_lean_rad = np.radians(5.0)  # ± per episode, about the board's horizontal (world y) axis
    min_slide_speed_mps = 0.02
    clean_goal = 0.85  # cleaned fraction for the Wiping stage
    touch_n = 1.0  # normal force above which the eraser counts as on the board (`touch_s`; a graze is not)
    reach_x_m = (0.35, 0.75)
    reach_y_m = 0.15
    lifted_m = 0.02
    resting_tol_m = 0.006
    place_tol_m = 0.06
    leave_dist_m = 0.20

    PARAMS = {
        "board_x_m": Param(nominal_board_x_m, -0.05, 0.05, "m", "board face (mid height) along world x", (1.0, 1.6)),
        "board_lean_rad": Param(0.0, -board_lean_rad, board_lean_rad, "rad", "board lean about world y", (-0.3, 0.3)),
        "eraser_dx_m": Param(0.0, -0.02, 0.02, "m", "eraser start x relative to 0.42 m before the board", (-0.1, 0.1)),
        "eraser_y_m": Param(0.72, -0.03, 0.03, "m", "eraser start along world y", (0.4, 1.0)),
        "eraser_mass_kg": Param(eraser_mass_kg, 0, 0, "kg", "eraser mass", (0.02, 1.0)),
        "min_normal_force_n": Param(
            min_normal_force_n, 0, 0, "N", "cleaning needs at least this normal force", (0, 50)
        ),
        "max_normal_force_n": Param(max_normal_force_n, 0, 0, "N", "above this for 1 s the board is marked", (5, 200)),
        # the demonstrator's, not the world's: > 0 scatters where its base stops for the pick (below)
        "pick_scatter_m": Param(
            0.0, 0, 0, "m", "operator's pick stop scattered within ± this in x and y (0: its standoff)", (0.0, 0.1)
        ),
        # the same for where its base stops in front of the board before the press (below)
        "press_scatter_m": Param(
            0.0,
            0,
            0,
            "m",
            "operator's stop before the board scattered within ± this along x (0: its reach)",
            (0.0, 0.1),
        ),
        # and sideways: 1 stops the base in front of the board's centre for every region, and the
        # arm reaches the stain sideways (the part of the behaviour that depends on where the stain
        # is then happens where the hand camera sees it, not during the drive; docs/policy.md)
        "press_at_centre": Param(
            0.0,
            0,
            0,
            "flag",
            "1: the operator's base stops before the board's centre, the arm reaches each stain",
            (0, 1),
        ),
        # and its hand's height on the way: 1 carries the eraser at the board's mid height whatever the
        # stain, so the one stain-dependent move before the press is the hand's, made at the board
        # where the hand camera sees the stain (docs/policy.md)
        "carry_at_centre": Param(
            0.0,
            0,
            0,
            "flag",
            "1: the operator carries the eraser at the board's mid height, then moves it to the stain at the board",
            (0, 1),
        ),
        # and when its hand leaves the carry pose: 1 moves it to where the press starts over the base's
        # last 10 cm to the stop, so the press does not start on the one frame the base stops (a moment
        # a policy's observation hardly shows; docs/policy.md "Why the press may not start")
        "reach_on_arrival": Param(
            0.0,
            0,
            0,
            "flag",
            "1: the operator's hand moves from the carry pose to the press start over the base's last 10 cm",
            (0, 1),
        ),
        # and how often it wipes every region before it judges the board: 1 stops after the first
        # pass that leaves it clean, so its demonstrations show a second pass only where that fell short
        "min_passes": Param(1.0, 0, 0, "passes", "the operator wipes every region at least this often", (1, 3)),
        # where the third-person camera stands: at the operator's stop before the board the base camera
        # sees only the board's lower part (none of a stain at 0.67–0.77 m, tests/sim/tasks/test_wipe.py)
        # and the hand camera mostly the eraser; the robot's default scene camera, aimed at the start,
        # barely sees the board. 1 puts it behind the robot's right shoulder, aimed at the board: the
        # board, the stain and the hand on it stay in view.
        "board_camera": Param(
            0.0,
            0,
            0,
            "flag",
            "1: the third-person camera looks at the board from behind the robot's right (0: the robot's default)",
            (0, 1),
        ),
        **BASE_START_PARAMS,
    }

    def __init__(self, params):
        super().__init__(params)
        r = self.rng
        self.board_x = self.draw("board_x_m")  # the face at the board's mid height
        self.lean_rad = self.draw("board_lean_rad")
        self.eraser_xy0 = np.array([self.board_x - 0.42 + self.draw("eraser_dx_m"), self.draw("eraser_y_m")])
        for name in (
            "eraser_mass_kg",
            "min_normal_force_n",
            "max_normal_force_n",
            "pick_scatter_m",
            "press_scatter_m",
            "press_at_centre",
            "carry_at_centre",
            "min_passes",
            "board_camera",
            "reach_on_arrival",
        ):
            setattr(self, name, self.draw(name))
        variant = params.variant or "id"
        if variant == "eval":
            variant = "id" if r.uniform() < 1 / 3 else "ood"
        if variant not in ("id", "ood"):
            raise ValueError(f"wipe variant must be id, ood or eval, got {params.variant!r}")
        self.stain_family = variant
        self.dirt0 = self._stains(variant)
        self.dirt = self.dirt0.copy()
        self.excess_s, self.marked, self.max_fn_n, self.fn_now_n, self.fn_felt_n = 0.0, False, 0.0, 0.0, 0.0
        self.touch_s, self.window_s, self.above_s = 0.0, 0.0, 0.0  # eraser on the board: in all, in, above the window

    @property
    def board_mid_z_m(self) -> float:
        return (self.board_z_m[0] + self.board_z_m[1]) / 2

    def face_x(self, z_m) -> np.ndarray | float:
        """World x of the board's face at height z (leaning away from the robot for lean > 0)."""
        return self.board_x + (np.asarray(z_m) - self.board_mid_z_m) * np.tan(self.lean_rad)

    def face_normal_world(self) -> np.ndarray:
        """Unit normal of the face, pointing into the board (away from the robot)."""
        return np.array([np.cos(self.lean_rad), 0.0, -np.sin(self.lean_rad)])

    # ---- board grid: cell (i, j) covers y ∈ y0 + [i, i+1]·CELL, z ∈ z0 + [j, j+1]·CELL
    @property
    def grid_shape(self) -> tuple[int, int]:
        return (
            round((self.board_y_m[1] - self.board_y_m[0]) / CELL_M),
            round((self.board_z_m[1] - self.board_z_m[0]) / CELL_M),
        )

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        ny, nz = self.grid_shape
        y = self.board_y_m[0] + (np.arange(ny) + 0.5) * CELL_M
        z = self.board_z_m[0] + (np.arange(nz) + 0.5) * CELL_M
        return y, z

    def _stains(self, family: str) -> np.ndarray:
        r = self.rng
        y, z = self.cell_centres()
        yy, zz = np.meshgrid(y, z, indexing="ij")
        dirt = np.zeros(self.grid_shape)
        if family == "id":
            for _ in range(int(r.integers(1, 3))):
                cy, cz = r.uniform(-0.15, 0.15), r.uniform(0.62, 0.82)
                hy, hz = r.uniform(0.05, 0.09), r.uniform(0.04, 0.07)
                dirt[(np.abs(yy - cy) < hy) & (np.abs(zz - cz) < hz)] = 1.0
        elif r.uniform() < 0.5:  # a diagonal stroke
            y0, z0 = r.uniform(-0.25, -0.05), r.uniform(0.55, 0.65)
            y1, z1 = y0 + r.uniform(0.2, 0.3), z0 + r.uniform(0.15, 0.25) * r.choice([-1, 1]) * 0.8 + 0.1
            t = np.clip(((yy - y0) * (y1 - y0) + (zz - z0) * (z1 - z0)) / ((y1 - y0) ** 2 + (z1 - z0) ** 2), 0, 1)
            dist = np.hypot(yy - (y0 + t * (y1 - y0)), zz - (z0 + t * (z1 - z0)))
            dirt[dist < 0.025] = 1.0
        else:  # scattered spots, nearer the edges
            for _ in range(int(r.integers(4, 7))):
                cy, cz = r.uniform(-0.3, 0.3), r.uniform(0.53, 0.9)
                dirt[np.hypot(yy - cy, zz - cz) < 0.025] = 1.0
        if not dirt.any():
            dirt[len(y) // 2, len(z) // 2] = 1.0
        return dirt

    def stain_boxes(self, margin_m: float = 0.03) -> list[tuple[float, float, float, float]]:
        """Bounding boxes (y_min, y_max, z_min, z_max) of connected stain regions (privileged)."""
        from scipy import ndimage

        y, z = self.cell_centres()
        labels, n = ndimage.label(self.dirt0 > 0)
        boxes = []
        for sl in ndimage.find_objects(labels):
            iy, iz = sl
            boxes.append(
                (
                    y[iy.start] - CELL_M / 2 - margin_m,
                    y[iy.stop - 1] + CELL_M / 2 + margin_m,
                    z[iz.start] - CELL_M / 2 - margin_m,
                    z[iz.stop - 1] + CELL_M / 2 + margin_m,
                )
            )
        return boxes

    def world_xml(self) -> str:
        bx = self.board_x
        (y0, y1), (z0, z1) = self.board_y_m, self.board_z_m
        ex, ey = self.eraser_xy0
        hx, hy, hz = self.eraser_half_m
        m = self.eraser_mass_kg
        centre = np.array([bx, 0.0, self.board_mid_z_m]) + 0.01 * self.face_normal_world()
        i = [m * (b * b + c * c) / 3 for a, b, c in ((hx, hy, hz), (hy, hx, hz), (hz, hx, hy))]
        # visual stain cells (no collision), only where there is dirt; alpha follows the dirt left
        vis = []
        ys, zs = self.cell_centres()
        k = round(VIS_CELL_M / CELL_M)
        for a in range(0, len(ys), k):
            for b in range(0, len(zs), k):
                if self.dirt0[a : a + k, b : b + k].any():
                    cy, cz = ys[a : a + k].mean(), zs[b : b + k].mean()
                    vis.append(
                        f'<geom name="stain_{a}_{b}" type="box" pos="{self.face_x(cz) - 0.0006:.4f} {cy:.4f} {cz:.4f}" '
                        f'size="0.0005 {VIS_CELL_M / 2} {VIS_CELL_M / 2}" euler="0 {self.lean_rad:.6f} 0" contype="0" '
                        f'conaffinity="0" rgba="0.15 0.15 0.45 1"/>'
                    )
        self._vis_cells = [(v.split('"')[1]) for v in vis]
        return f"""
    <geom name="board" type="box" pos="{centre[0]:.5f} {(y0 + y1) / 2} {centre[2]:.5f}" euler="0 {self.lean_rad:.6f} 0" size="0.01 {(y1 - y0) / 2} {(z1 - z0) / 2}" {WORLD_GEOM} friction="0.3 0.005 0.0001" rgba="0.97 0.97 0.97 1"/>
    <geom name="board_stand" type="box" pos="{bx + 0.06} 0 0.225" size="0.04 0.3 0.225" {WORLD_GEOM} rgba="0.4 0.4 0.45 1"/>
    <geom name="side_table" type="box" pos="{ex + 0.1} {ey} {self.table_top_m / 2}" size="0.2 0.18 {self.table_top_m / 2}" {WORLD_GEOM} rgba="0.55 0.4 0.25 1"/>
    <body name="eraser" pos="{ex} {ey} {self.table_top_m + hz + 0.001}">
      <freejoint name="eraser_free"/>
      <inertial pos="0 0 0" mass="{m}" diaginertia="{i[0]:.6g} {i[1]:.6g} {i[2]:.6g}"/>
      <geom name="eraser_geom" type="box" size="{hx} {hy} {hz}" {WORLD_GEOM} friction="0.3 0.005 0.0001" rgba="0.9 0.2 0.2 1"/>
    </body>
    {"".join(vis)}"""

    def setup(self, sim) -> None:
        super().setup(sim)
        m = sim.model
        self.eraser_body = m.body("eraser").id
        self.eraser_geoms = geoms_of_body(m, "eraser")
        self.board_geom = m.geom("board").id
        self.vis_ids = [(m.geom(n).id, n) for n in self._vis_cells]
        self.dirt = self.dirt0.copy()
        self.excess_s, self.marked, self.max_fn_n, self.fn_now_n, self.fn_felt_n = 0.0, False, 0.0, 0.0, 0.0
        self.touch_s, self.window_s, self.above_s = 0.0, 0.0, 0.0  # eraser on the board: in all, in, above the window
        self._corner_signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
        if self.board_camera:  # fixed in the world (a lab camera), aimed at the board's nominal place
            bx = self.nominal_board_x_m
            aim_camera(m, "third", pos_m=(bx - 0.65, -0.5, 1.25), look_at_m=(bx + 0.02, 0.0, 0.72), fovy_deg=75.0)

    def eraser_pos(self) -> np.ndarray:
        return self.sim.data.xpos[self.eraser_body].copy()

    def cleaned_fraction(self) -> float:
        return float(1.0 - self.dirt.sum() / self.dirt0.sum())

    def step_physics(self, sim) -> None:

        self._step_contact(sim)
        a = 1.0 / (sim.control_hz * self.force_filter_s)
        self.fn_felt_n += a * (self.fn_now_n - self.fn_felt_n)

    def _step_contact(self, sim) -> None:
        import mujoco

        d, m = sim.data, sim.model
        n = d.ncon
        self.fn_now_n = 0.0
        if not n:
            return
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        e = self.eraser_geoms[0]
        sel = np.flatnonzero(((g1 == e) & (g2 == self.board_geom)) | ((g2 == e) & (g1 == self.board_geom)))
        if not len(sel):
            self.excess_s = 0.0
            return
        f6 = np.zeros(6)
        fn = 0.0
        for i in sel:
            mujoco.mj_contactForce(m, d, int(i), f6)
            fn += f6[0]
        if not self.force_window(fn, 1.0 / sim.control_hz):
            return
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self.eraser_body, vel, 0)
        v_slide = float(np.hypot(vel[4], vel[5]))  # world y, z (the board plane)
        if v_slide < self.min_slide_speed_mps:
            return
        # the contact patch: the eraser's corners within 8 mm of the board face, projected on it
        # (MuJoCo's box–box contact points can all lie on one edge when the eraser tilts a little)
        rot = d.xmat[self.eraser_body].reshape(3, 3)
        corners = d.xpos[self.eraser_body] + (self._corner_signs * self.eraser_half_m) @ rot.T
        depth = (corners - np.array([self.board_x, 0.0, self.board_mid_z_m])) @ self.face_normal_world()
        near = corners[depth > -0.008]
        pts = near if len(near) >= 2 else d.contact.pos[sel]
        pad = 0.003
        y_lo, y_hi = pts[:, 1].min() - pad, pts[:, 1].max() + pad
        z_lo, z_hi = pts[:, 2].min() - pad, pts[:, 2].max() + pad
        ys, zs = self.cell_centres()
        iy = (ys >= y_lo) & (ys <= y_hi)
        iz = (zs >= z_lo) & (zs <= z_hi)
        self.dirt[np.ix_(iy, iz)] *= np.exp(-self.removal_per_n_m * fn * v_slide / sim.control_hz)

    def force_window(self, fn: float, dt: float) -> bool:
        """Account one tick of eraser normal force `fn` (N): True when it may clean (inside the
        window); a sustained excess of `excess_limit_s` marks the board for good."""
        self.fn_now_n = fn
        self.max_fn_n = max(self.max_fn_n, fn)
        inside = self.min_normal_force_n <= fn <= self.max_normal_force_n
        if fn > self.touch_n:  # the time split of the press, for telling an overshoot from a miss (metrics)
            self.touch_s += dt
            self.window_s += dt if inside else 0.0
            self.above_s += dt if fn > self.max_normal_force_n else 0.0
        self.excess_s = self.excess_s + dt if fn > self.max_normal_force_n else 0.0
        if self.excess_s >= self.excess_limit_s - 1e-9:
            self.marked = True
        return inside

    def update_visuals(self, sim) -> None:
        k = round(VIS_CELL_M / CELL_M)
        for gid, name in self.vis_ids:
            a, b = (int(x) for x in name.split("_")[1:])
            d0 = self.dirt0[a : a + k, b : b + k]
            sim.model.geom_rgba[gid, 3] = float(self.dirt[a : a + k, b : b + k].sum() / max(d0.sum(), 1e-9))

    def stage_conditions(self, sim) -> np.ndarray:
        p = self.eraser_pos()
        p_b = world_to_base(sim, p)
        speed = float(np.linalg.norm(sim.data.qvel[0:2]))
        bottom = p[2] - self.eraser_half_m[2]
        held = grasped(sim, self.eraser_geoms)
        resting = abs(bottom - self.table_top_m) < self.resting_tol_m
        home = np.linalg.norm(p[:2] - self.eraser_xy0) < self.place_tol_m
        ee = sim.data.site_xpos[sim.ee_site]
        return np.array(
            [
                self.reach_x_m[0] < p_b[0] < self.reach_x_m[1] and abs(p_b[1]) < self.reach_y_m and speed < 0.05,
                held and bottom > self.table_top_m + self.lifted_m,
                self.cleaned_fraction() >= self.clean_goal and not self.marked,
                resting and home and not any_finger_touch(sim, self.eraser_geoms),
                resting and home and np.linalg.norm(ee - p) > self.leave_dist_m,
            ]
        )

    def metrics(self) -> dict:
        return {
            "cleaned_fraction": self.cleaned_fraction(),
            "stain_family": self.stain_family,
            "board_marked": bool(self.marked),
            "max_normal_force_n": float(self.max_fn_n),
            "touch_s": float(self.touch_s),
            "in_window_s": float(self.window_s),
            "above_window_s": float(self.above_s),
        }
