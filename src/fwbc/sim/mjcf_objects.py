"""Scene objects for the bare-scene scenarios (world geoms: contype=1, conaffinity=3)."""

from __future__ import annotations

from fwbc.robot.mjcf import WORLD_GEOM


def payload_xml(mass_kg: float, half_size_m: float = 0.02) -> str:
    """A cube of known mass (the calibration payload), placed in the gripper by the scenario."""
    i = mass_kg * (2 * half_size_m) ** 2 / 6
    h = half_size_m
    return f"""
    <body name="payload" pos="0 0 2.0">
      <freejoint name="payload_free"/>
      <inertial pos="0 0 0" mass="{mass_kg:.6g}" diaginertia="{i:.6g} {i:.6g} {i:.6g}"/>
      <geom name="payload_geom" type="box" size="{h} {h} {h}" {WORLD_GEOM}
            friction="1.0 0.02 0.001" rgba="0.2 0.5 0.9 1"/>
    </body>"""


def wall_xml(x_m: float) -> str:
    return f"""
    <geom name="wall" type="box" pos="{x_m + 0.05} 0 0.75" size="0.05 1.5 0.75" {WORLD_GEOM} rgba="0.8 0.8 0.75 1"/>"""
