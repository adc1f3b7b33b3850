"""Procedural MJCF of the reference embodiment, written from `RobotFigures`.

Why a string generator rather than a file: the model is data computed from the documented
figures, so changing a figure changes the model, and nothing is downloaded. Pinocchio parses
the same XML (robot.pin_model), so the two dynamics agree by construction.

Conventions: radians, `implicitfast`, 1 ms step, elliptic cones, primitive collision geometry.
Every body carries an explicit <inertial> so MuJoCo and Pinocchio use identical inertias.
Robot geoms are contype=2/conaffinity=1 (they collide with the world, not with each other);
world geoms are contype=1/conaffinity=3.
"""

from __future__ import annotations

from dataclasses import dataclass

from fwbc.robot.description import (
    ARM_JOINT_NAMES,
    EE_SITE,
    IMU_SITE,
    LEG_JOINT_NAMES,
    LEG_NAMES,
    STEER_JOINT_NAMES,
    WHEEL_JOINT_NAMES,
    RobotFigures,
    leg_signs,
)
from fwbc.robot.kinematics import leg_ik_sagittal

ROBOT_GEOM = 'contype="2" conaffinity="1"'
WORLD_GEOM = 'contype="1" conaffinity="3"'


@dataclass(frozen=True)
class JointPassive:
    """Nominal joint passive dynamics written into the model (randomised per episode by the sim)."""

    arm_damping_nms: tuple[float, ...] = (0.30, 0.30, 0.20, 0.05, 0.05, 0.03)
    arm_frictionloss_nm: tuple[float, ...] = (0.35, 0.40, 0.30, 0.08, 0.08, 0.05)
    arm_armature_kgm2: tuple[float, ...] = (0.030, 0.030, 0.020, 0.004, 0.004, 0.002)
    leg_damping_nms: float = 0.3
    leg_frictionloss_nm: float = 0.3
    leg_armature_kgm2: float = 0.04
    steer_damping_nms: float = 0.1
    steer_frictionloss_nm: float = 0.1
    steer_armature_kgm2: float = 0.005
    wheel_damping_nms: float = 0.02
    wheel_frictionloss_nm: float = 0.05
    wheel_armature_kgm2: float = 0.005


@dataclass(frozen=True)
class ServoGains:
    """Joint-level servo gains run inside the motor drivers (1 kHz, MuJoCo actuators)."""

    arm_kp_nm_per_rad: tuple[float, ...] = (120.0, 160.0, 120.0, 30.0, 30.0, 20.0)
    arm_kd_nms_per_rad: tuple[float, ...] = (4.0, 5.0, 4.0, 0.8, 0.8, 0.5)
    leg_kp_nm_per_rad: float = 180.0
    leg_kd_nms_per_rad: float = 4.0
    wheel_kv_nms_per_rad: float = 3.0
    steer_kp_nm_per_rad: float = 60.0
    steer_kd_nms_per_rad: float = 1.5
    gripper_kp_n_per_m: float = 4000.0  # ≈ 45 N squeeze on a 22 mm bar: enough to press a lever it holds
    gripper_kd_ns_per_m: float = 40.0


def _inertial(mass: float, size: tuple[float, float, float], pos=(0.0, 0.0, 0.0)) -> str:
    """Solid-box inertia (half sizes) — an explicit, documented approximation of each link."""
    a, b, c = (2 * s for s in size)
    ixx = mass * (b * b + c * c) / 12
    iyy = mass * (a * a + c * c) / 12
    izz = mass * (a * a + b * b) / 12
    return (
        f'<inertial pos="{pos[0]:.6g} {pos[1]:.6g} {pos[2]:.6g}" mass="{mass:.6g}" '
        f'diaginertia="{ixx:.6g} {iyy:.6g} {izz:.6g}"/>'
    )


def _cyl_inertial(mass: float, radius: float, length: float) -> str:
    """Cylinder about its local y axis (wheels)."""
    i_axis = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12
    return f'<inertial pos="0 0 0" mass="{mass:.6g}" diaginertia="{i_perp:.6g} {i_axis:.6g} {i_perp:.6g}"/>'


def _joint(name, axis, rng, damping, friction, armature, kind="hinge") -> str:
    rng_attr = f'range="{rng[0]:.6g} {rng[1]:.6g}" limited="true"' if rng is not None else 'limited="false"'
    return (
        f'<joint name="{name}" type="{kind}" axis="{axis}" {rng_attr} damping="{damping:.6g}" '
        f'frictionloss="{friction:.6g}" armature="{armature:.6g}"/>'
    )


def _leg_xml(fig: RobotFigures, leg: str, jp: JointPassive) -> str:
    lg = fig.legs
    sx, sy = leg_signs(leg)
    hip = (sx * lg.hip_x_m, sy * lg.hip_y_m, 0.0)
    j = lambda n, axis, rng: _joint(  # noqa: E731
        f"{leg}_{n}", axis, rng, jp.leg_damping_nms, jp.leg_frictionloss_nm, jp.leg_armature_kgm2
    )
    r = lg.wheel_radius_m
    # The steering axis is vertical at the nominal stance: its body is counter-rotated by the
    # shank's nominal pitch (hip + knee), so the steer joint's z axis is the world vertical there.
    hip0, knee0 = leg_ik_sagittal(0.0, -fig.nominal_leg_extension_m, lg.thigh_m, lg.shank_m)
    shank_pitch = hip0 + knee0
    return f"""
    <body name="{leg}_abad" pos="{hip[0]} {hip[1]} {hip[2]}">
      {_inertial(lg.abad_mass_kg, (0.05, 0.04, 0.04), (0, sy * lg.abad_offset_y_m / 2, 0))}
      {j("hip_abad", "1 0 0", lg.abad_range_rad)}
      <geom type="cylinder" size="0.045 0.03" euler="1.5708 0 0" pos="0 {sy * lg.abad_offset_y_m / 2} 0" {ROBOT_GEOM} rgba="0.25 0.25 0.28 1"/>
      <body name="{leg}_thigh" pos="0 {sy * lg.abad_offset_y_m} 0">
        {_inertial(lg.thigh_mass_kg, (0.03, 0.025, lg.thigh_m / 2), (0, 0, -lg.thigh_m / 2))}
        {j("hip_pitch", "0 1 0", lg.hip_range_rad)}
        <geom type="capsule" fromto="0 0 0 0 0 {-lg.thigh_m}" size="0.03" {ROBOT_GEOM} rgba="0.3 0.3 0.33 1"/>
        <body name="{leg}_shank" pos="0 0 {-lg.thigh_m}">
          {_inertial(lg.shank_mass_kg, (0.02, 0.02, lg.shank_m / 2), (0, 0, -lg.shank_m / 2))}
          {j("knee", "0 1 0", lg.knee_range_rad)}
          <geom type="capsule" fromto="0 0 0 0 0 {-lg.shank_m}" size="0.022" {ROBOT_GEOM} rgba="0.35 0.35 0.38 1"/>
          <body name="{leg}_steer" pos="0 {sy * lg.wheel_offset_y_m} {-lg.shank_m}" euler="0 {-shank_pitch:.6f} 0">
            {_inertial(lg.steer_mass_kg, (0.02, 0.02, 0.02))}
            {_joint(f"{leg}_steer", "0 0 1", lg.steer_range_rad, jp.steer_damping_nms, jp.steer_frictionloss_nm, jp.steer_armature_kgm2)}
            <body name="{leg}_wheel_link">
              {_cyl_inertial(lg.wheel_mass_kg, r, lg.wheel_width_m)}
              {_joint(f"{leg}_wheel", "0 1 0", None, jp.wheel_damping_nms, jp.wheel_frictionloss_nm, jp.wheel_armature_kgm2)}
              <geom name="{leg}_wheel_geom" type="cylinder" size="{r} {lg.wheel_width_m / 2}" euler="1.5708 0 0" {ROBOT_GEOM} friction="1.0 0.01 0.001" rgba="0.1 0.1 0.1 1"/>
              <site name="{leg}_wheel_centre" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>"""


def _arm_xml(fig: RobotFigures, jp: JointPassive) -> str:
    a = fig.arm
    m = a.link_mass_kg
    rng = a.joint_range_rad
    j = lambda i, axis: _joint(  # noqa: E731
        ARM_JOINT_NAMES[i], axis, rng[i], jp.arm_damping_nms[i], jp.arm_frictionloss_nm[i], jp.arm_armature_kgm2[i]
    )
    mx, my, mz = a.mount_xyz_m
    up, fo, wr, ee = a.upper_arm_m, a.forearm_m, a.wrist_m, a.ee_offset_m
    s = a.finger_stroke_m
    fl = 0.05  # finger length along E's x axis
    return f"""
    <body name="arm_link1" pos="{mx} {my} {mz}">
      {_inertial(m[0], (0.05, 0.05, a.shoulder_height_m / 2), (0, 0, a.shoulder_height_m / 2))}
      {j(0, "0 0 1")}
      <geom type="cylinder" size="0.05 {a.shoulder_height_m / 2}" pos="0 0 {a.shoulder_height_m / 2}" {ROBOT_GEOM} rgba="0.8 0.8 0.82 1"/>
      <body name="arm_link2" pos="0 0 {a.shoulder_height_m}">
        {_inertial(m[1], (up / 2, 0.035, 0.035), (up / 2, 0, 0))}
        {j(1, "0 1 0")}
        <geom type="capsule" fromto="0 0 0 {up} 0 0" size="0.035" {ROBOT_GEOM} rgba="0.85 0.85 0.87 1"/>
        <body name="arm_link3" pos="{up} 0 0">
          {_inertial(m[2], (fo / 2, 0.03, 0.03), (fo / 2, 0, 0))}
          {j(2, "0 1 0")}
          <geom type="capsule" fromto="0 0 0 {fo} 0 0" size="0.03" {ROBOT_GEOM} rgba="0.85 0.85 0.87 1"/>
          <body name="arm_link4" pos="{fo} 0 0">
            {_inertial(m[3], (wr / 2, 0.03, 0.03), (wr / 2, 0, 0))}
            {j(3, "1 0 0")}
            <geom type="cylinder" size="0.03 {wr / 2}" pos="{wr / 2} 0 0" euler="0 1.5708 0" {ROBOT_GEOM} rgba="0.6 0.6 0.62 1"/>
            <body name="arm_link5" pos="{wr} 0 0">
              {_inertial(m[4], (wr / 2, 0.03, 0.03), (wr / 2, 0, 0))}
              {j(4, "0 1 0")}
              <geom type="cylinder" size="0.028 {wr / 2}" pos="{wr / 2} 0 0" euler="0 1.5708 0" {ROBOT_GEOM} rgba="0.6 0.6 0.62 1"/>
              <body name="arm_link6" pos="{wr} 0 0">
                {_inertial(m[5], (0.035, 0.05, 0.03), (0.035, 0, 0))}
                {j(5, "1 0 0")}
                <geom name="palm" type="box" size="0.02 0.055 0.025" pos="{ee - fl - 0.02} 0 0" {ROBOT_GEOM} rgba="0.2 0.2 0.22 1"/>
                <camera name="hand" pos="{ee - fl - 0.03} 0 0.05" xyaxes="0 -1 0 0.3 0 1" fovy="75"/>
                <site name="{EE_SITE}" pos="{ee} 0 0" size="0.012" rgba="1 0 0 0.6"/>
                <body name="finger_left" pos="{ee - fl / 2} 0 0">
                  {_inertial(a.finger_mass_kg, (fl / 2, 0.006, 0.015))}
                  <joint name="gripper_left" type="slide" axis="0 1 0" range="0 {s}" limited="true" damping="2" armature="0.01"/>
                  <geom name="finger_left_pad" type="box" size="{fl / 2} 0.006 0.015" pos="0 0.006 0" {ROBOT_GEOM} condim="4" friction="1.2 0.03 0.001" rgba="0.1 0.1 0.1 1"/>
                </body>
                <body name="finger_right" pos="{ee - fl / 2} 0 0">
                  {_inertial(a.finger_mass_kg, (fl / 2, 0.006, 0.015))}
                  <joint name="gripper_right" type="slide" axis="0 -1 0" range="0 {s}" limited="true" damping="2" armature="0.01"/>
                  <geom name="finger_right_pad" type="box" size="{fl / 2} 0.006 0.015" pos="0 -0.006 0" {ROBOT_GEOM} condim="4" friction="1.2 0.03 0.001" rgba="0.1 0.1 0.1 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""


def _actuators_xml(fig: RobotFigures, gains: ServoGains) -> str:
    """Two actuators per servoed joint: the driver's PD (`pd_*`) and a torque feed-forward (`ff_*`).

    Their sum is the motor torque; the joint's `actuatorfrcrange` is the motor saturation.
    """
    lines = []
    for i, name in enumerate(ARM_JOINT_NAMES):
        kp, kd = gains.arm_kp_nm_per_rad[i], gains.arm_kd_nms_per_rad[i]
        lines.append(f'<position name="pd_{name}" joint="{name}" kp="{kp}" kv="{kd}" ctrllimited="false"/>')
    for name in LEG_JOINT_NAMES:
        lines.append(
            f'<position name="pd_{name}" joint="{name}" kp="{gains.leg_kp_nm_per_rad}" kv="{gains.leg_kd_nms_per_rad}" ctrllimited="false"/>'
        )
    for name in STEER_JOINT_NAMES:
        lines.append(
            f'<position name="pd_{name}" joint="{name}" kp="{gains.steer_kp_nm_per_rad}" kv="{gains.steer_kd_nms_per_rad}" ctrllimited="false"/>'
        )
    for name in WHEEL_JOINT_NAMES:
        lines.append(
            f'<velocity name="vel_{name}" joint="{name}" kv="{gains.wheel_kv_nms_per_rad}" ctrllimited="false"/>'
        )
    for name in ARM_JOINT_NAMES + LEG_JOINT_NAMES + WHEEL_JOINT_NAMES:
        lines.append(f'<motor name="ff_{name}" joint="{name}" ctrllimited="false"/>')
    lines.append(
        f'<position name="pd_gripper" joint="gripper_left" kp="{gains.gripper_kp_n_per_m}" kv="{gains.gripper_kd_ns_per_m}" '
        f'ctrllimited="true" ctrlrange="0 {fig.arm.finger_stroke_m}" forcelimited="true" '
        f'forcerange="{-fig.arm.gripper_force_limit_n} {fig.arm.gripper_force_limit_n}"/>'
    )
    return "\n    ".join(lines)


def _frcrange_xml(fig: RobotFigures) -> str:
    """Motor saturation as joint actuator-force ranges (applies to the PD + feed-forward sum)."""
    out = []
    for i, name in enumerate(ARM_JOINT_NAMES):
        lim = fig.arm.torque_limit_nm[i]
        out.append((name, lim))
    out += [(n, fig.legs.leg_torque_limit_nm) for n in LEG_JOINT_NAMES]
    out += [(n, fig.legs.steer_torque_limit_nm) for n in STEER_JOINT_NAMES]
    out += [(n, fig.legs.wheel_torque_limit_nm) for n in WHEEL_JOINT_NAMES]
    return out


def _sensors_xml() -> str:
    s = [
        f'<framequat name="imu_quat" objtype="site" objname="{IMU_SITE}"/>',
        f'<gyro name="imu_gyro" site="{IMU_SITE}"/>',
        f'<accelerometer name="imu_acc" site="{IMU_SITE}"/>',
    ]
    s += [f'<jointactuatorfrc name="tau_{n}" joint="{n}"/>' for n in ARM_JOINT_NAMES + LEG_JOINT_NAMES]
    return "\n    ".join(s)


def robot_body_xml(fig: RobotFigures, jp: JointPassive) -> str:
    b = fig.base_half_size_m
    legs = "".join(_leg_xml(fig, leg, jp) for leg in LEG_NAMES)
    h0 = fig.nominal_base_height_m
    return f"""
    <body name="base" pos="0 0 {h0:.4f}">
      <freejoint name="base_free"/>
      {_inertial(fig.base_mass_kg, b)}
      <geom name="base_geom" type="box" size="{b[0]} {b[1]} {b[2]}" {ROBOT_GEOM} rgba="0.9 0.55 0.1 1"/>
      <site name="{IMU_SITE}" pos="0 0 0" size="0.01"/>
      <camera name="base" pos="{b[0] + 0.005} 0 0.02" xyaxes="0 -1 0 0.2 0 1" fovy="80"/>
      {legs}
      {_arm_xml(fig, jp)}
    </body>"""


def build_mjcf(
    fig: RobotFigures | None = None,
    passive: JointPassive | None = None,
    gains: ServoGains | None = None,
    world_xml: str = "",
    include_floor: bool = True,
    equality_xml: str = "",
) -> str:
    """Full MJCF: options, robot, floor, third-person camera, plus `world_xml` (scene objects) and
    `equality_xml` (scene constraints, e.g. a door latch)."""
    fig = fig or RobotFigures()
    passive = passive or JointPassive()
    gains = gains or ServoGains()
    floor = (
        f'<geom name="floor" type="plane" size="0 0 0.05" {WORLD_GEOM} friction="1.0 0.01 0.001" material="grid"/>'
        if include_floor
        else ""
    )
    xml = f"""<mujoco model="fwbc_m20_arm">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.58 0.6" rgb2="0.45 0.48 0.5" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"/>
    {floor}
    <camera name="third" pos="1.4 -1.9 1.3" xyaxes="0.806 0.592 0 -0.3 0.41 0.86" fovy="60"/>
    {robot_body_xml(fig, passive)}
    {world_xml}
  </worldbody>
  <equality>
    <joint name="gripper_mimic" joint1="gripper_right" joint2="gripper_left" polycoef="0 1 0 0 0" solref="0.005 1"/>
    {equality_xml}
  </equality>
  <actuator>
    {_actuators_xml(fig, gains)}
  </actuator>
  <sensor>
    {_sensors_xml()}
  </sensor>
</mujoco>
"""
    return _apply_actuatorfrcrange(xml, fig)


def _apply_actuatorfrcrange(xml: str, fig: RobotFigures) -> str:
    """Insert `actuatorfrcrange` into each servoed joint's element (motor saturation)."""
    for name, lim in _frcrange_xml(fig):
        tag = f'<joint name="{name}" '
        assert xml.count(tag) == 1, name
        xml = xml.replace(tag, f'{tag}actuatorfrcrange="{-lim} {lim}" ')
    return xml
