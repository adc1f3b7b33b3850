"""Figures of the reference embodiment: an M20-class wheel-legged quadruped with a CM1-class arm.

Every length is in metres, every mass in kilograms, every angle in radians. The figures come
from DESIGN.md §4; where the design is silent the value here is our choice (see docs/robot.md).
The MJCF (robot.mjcf) and the Pinocchio model (robot.pin_model) are both built from these.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

LEG_NAMES: tuple[str, ...] = ("fl", "fr", "rl", "rr")
LEG_JOINT_KINDS: tuple[str, ...] = ("hip_abad", "hip_pitch", "knee")
ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"arm_j{i}" for i in range(1, 7))
LEG_JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{k}" for leg in LEG_NAMES for k in LEG_JOINT_KINDS)
STEER_JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_steer" for leg in LEG_NAMES)
WHEEL_JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_wheel" for leg in LEG_NAMES)
GRIPPER_JOINT_NAMES: tuple[str, ...] = ("gripper_left", "gripper_right")

ROBOT_ID = "fwbc_m20_arm_sim"  # written into every checkpoint; a checkpoint for another robot is refused
EE_SITE = "ee"  # end-effector control frame E (between the fingertips)
BODY_FRAME_BODY = "base"  # body frame B = the base body's frame (origin at the base centre)
IMU_SITE = "imu"


@dataclass(frozen=True)
class LegFigures:
    hip_x_m: float = 0.314
    hip_y_m: float = 0.0685
    abad_offset_y_m: float = 0.080  # lateral offset from the ab/ad axis to the thigh plane
    wheel_offset_y_m: float = 0.040  # wheel mid-plane outboard of the shank
    thigh_m: float = 0.25
    shank_m: float = 0.25
    abad_mass_kg: float = 0.75
    thigh_mass_kg: float = 1.45
    shank_mass_kg: float = 0.60
    # Steering joint above each wheel (our addition, allowed by DESIGN.md §4): lets the base
    # track vy and turn without skid-steer scrub, which a 0.63 m × 0.30 m footprint cannot do.
    steer_mass_kg: float = 0.15
    steer_torque_limit_nm: float = 12.0
    steer_range_rad: tuple[float, float] = (-2.0, 2.0)
    wheel_radius_m: float = 0.09
    wheel_width_m: float = 0.054
    wheel_mass_kg: float = 0.64
    leg_torque_limit_nm: float = 76.0
    wheel_torque_limit_nm: float = 21.6
    abad_range_rad: tuple[float, float] = (-0.6, 0.6)
    hip_range_rad: tuple[float, float] = (-1.5, 2.5)
    knee_range_rad: tuple[float, float] = (-2.6, -0.3)


@dataclass(frozen=True)
class ArmFigures:
    mount_xyz_m: tuple[float, float, float] = (0.10, 0.0, 0.075)  # arm base on the body top, in B
    shoulder_height_m: float = 0.09
    upper_arm_m: float = 0.24
    forearm_m: float = 0.20
    wrist_m: float = 0.04  # j4→j5 and j5→j6 offsets
    ee_offset_m: float = 0.12  # j6 → E (between the fingertips)
    # link masses j1..j6 (link 6 includes the gripper palm); fingers separately
    link_mass_kg: tuple[float, ...] = (0.80, 1.20, 0.85, 0.40, 0.35, 0.50)
    finger_mass_kg: float = 0.08
    finger_stroke_m: float = 0.04  # each finger, 0 = closed
    torque_limit_nm: tuple[float, ...] = (40.0, 45.0, 30.0, 10.0, 10.0, 8.0)
    joint_range_rad: tuple[tuple[float, float], ...] = (
        (-2.8, 2.8),
        (-2.6, 0.6),
        (-0.2, 2.8),
        (-2.8, 2.8),
        (-1.9, 1.9),
        (-2.8, 2.8),
    )
    gripper_force_limit_n: float = 40.0


@dataclass(frozen=True)
class RobotFigures:
    base_mass_kg: float = 15.9
    base_half_size_m: tuple[float, float, float] = (0.36, 0.10, 0.075)
    legs: LegFigures = field(default_factory=LegFigures)
    arm: ArmFigures = field(default_factory=ArmFigures)
    nominal_leg_extension_m: float = 0.38  # hip → wheel centre, vertical, at nominal stance

    @property
    def total_mass_kg(self) -> float:
        lg, arm = self.legs, self.arm
        leg = lg.abad_mass_kg + lg.thigh_mass_kg + lg.shank_mass_kg + lg.steer_mass_kg + lg.wheel_mass_kg
        return self.base_mass_kg + 4 * leg + sum(arm.link_mass_kg) + 2 * arm.finger_mass_kg

    @property
    def nominal_base_height_m(self) -> float:
        return self.legs.wheel_radius_m + self.nominal_leg_extension_m

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# Leg sign conventions: +1 for left legs (y > 0), -1 for right; +1 for front (x > 0), -1 for rear.
def leg_signs(leg: str) -> tuple[int, int]:
    return (1 if leg[0] == "f" else -1, 1 if leg[1] == "l" else -1)
