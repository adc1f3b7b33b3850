"""Every simulation parameter in one frozen config; defaults are documented in docs/sim.md.

Units are in the names. Tuples hold one value per arm joint (j1..j6); leg values are shared by
the twelve leg joints.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

from fwbc.robot.description import RobotFigures
from fwbc.robot.interface import CONTROL_HZ
from fwbc.robot.mjcf import JointPassive, ServoGains


@dataclass(frozen=True)
class MotorEffects:
    """What a real joint module does that an ideal torque source does not."""

    # cogging / torque ripple: tau_ripple = A sin(n q + phi), joint side, not seen by the current sensor
    arm_ripple_amp_nm: tuple[float, ...] = (0.08, 0.10, 0.06, 0.02, 0.02, 0.012)
    leg_ripple_amp_nm: float = 0.2
    ripple_cycles_per_rad: float = 6.0  # ≈ 38 ripple cycles per joint revolution
    # command dead zone: |command| below this produces no torque, above it is shifted by it
    arm_deadzone_nm: tuple[float, ...] = (0.05, 0.05, 0.04, 0.01, 0.01, 0.008)
    leg_deadzone_nm: float = 0.1
    # current-sensor model: tau_meas = (1 + gain_err) * tau_motor + offset + noise
    tau_noise_frac: float = 0.02  # noise s.d. as a fraction of |tau_motor|
    tau_noise_floor_nm: float = 0.02  # noise s.d. floor
    arm_tau_offset_sd_nm: float = 0.08  # per-episode constant offset, s.d.
    leg_tau_offset_sd_nm: float = 0.3
    tau_gain_err_max: float = 0.03  # per-episode uniform in ±this
    # --- off by default; the `hard` profile turns them on (docs/sim.md, "Profiles") -------------
    # load-dependent (gear-efficiency) friction: the arm's dry friction grows by this fraction of |τ_motor|
    arm_load_friction_frac: tuple[float, ...] = (0.0,) * 6
    # Stribeck: breakaway friction = ratio × Coulomb, decaying to Coulomb with speed (exp(−(q̇/v_s)²))
    arm_stribeck_ratio: float = 1.0
    stribeck_velocity_rps: float = 0.02
    # slow thermal drift over an episode (warm-up, time constant `thermal_tau_s`): the arm's dry
    # friction falls by a per-episode fraction drawn from this range; the current-sensor offsets move
    # by N(0, this s.d.) per joint along the same curve
    friction_warmup_drop: tuple[float, float] = (0.0, 0.0)
    arm_tau_offset_drift_sd_nm: float = 0.0
    thermal_tau_s: float = 120.0
    # the logged command is the controller's: kp(q* − q_meas) − kd q̇_meas + ff from the sample the
    # controller holds (measured, quantised, delayed), not from the true state
    tau_cmd_from_measured: bool = False


@dataclass(frozen=True)
class SensorEffects:
    encoder_counts_per_rev: int = 65536  # 16-bit joint-side encoders
    joint_vel_noise_sd_rps: float = 0.01
    gyro_noise_sd_rps: float = 0.004
    gyro_bias_walk_rps_per_sqrt_s: float = 0.0005
    acc_noise_sd_mps2: float = 0.05
    acc_bias_walk_mps2_per_sqrt_s: float = 0.004
    quat_noise_sd_rad: float = 0.002  # orientation-filter noise on the IMU quaternion
    latency_ticks: int = 0  # proprioception delay, in 200 Hz ticks
    latency_ticks_max: int | None = None  # if set: per-episode uniform in [latency_ticks, this]
    velocity_from_encoder: bool = False  # joint velocity = difference of encoder readings (no own channel)


# Sensor settings a robustness sweep may set through `--task-param sim.sensors.FIELD=V|xK` (and the
# current sensor's, `sim.motor.FIELD`): field → (unit, limits of the value). The limits are the
# physically meaningful span (a noise s.d. ≥ 0 and at most ~100× the nominal; latency ≤ 100 ms).
SENSOR_SETTINGS: dict[str, tuple[str, tuple[float, float]]] = {
    "sensors.encoder_counts_per_rev": ("counts/rev (0 = exact)", (0, 2**24)),
    "sensors.joint_vel_noise_sd_rps": ("rad/s", (0.0, 1.0)),
    "sensors.gyro_noise_sd_rps": ("rad/s", (0.0, 0.5)),
    "sensors.gyro_bias_walk_rps_per_sqrt_s": ("rad/s/√s", (0.0, 0.05)),
    "sensors.acc_noise_sd_mps2": ("m/s²", (0.0, 5.0)),
    "sensors.acc_bias_walk_mps2_per_sqrt_s": ("m/s²/√s", (0.0, 0.5)),
    "sensors.quat_noise_sd_rad": ("rad", (0.0, 0.2)),
    "sensors.latency_ticks": ("ticks of 5 ms", (0, 20)),
    "sensors.latency_ticks_max": ("ticks of 5 ms", (0, 20)),
    "motor.tau_noise_frac": ("fraction of |τ_motor|", (0.0, 1.0)),
    "motor.tau_noise_floor_nm": ("N·m", (0.0, 2.0)),
    "motor.arm_tau_offset_sd_nm": ("N·m", (0.0, 5.0)),
    "motor.leg_tau_offset_sd_nm": ("N·m", (0.0, 10.0)),
    "motor.tau_gain_err_max": ("fraction", (0.0, 0.5)),
}


@dataclass(frozen=True)
class PlantError:
    """The arm as built differs from its description (which the estimators and the WBC use): each
    arm link's centre of mass moves by a fraction of max(its distance from the joint, 2 cm) in a
    random direction, each principal inertia by ±fraction. Drawn once per robot unit (`unit_seed`),
    not per episode: one physical robot, whose CAD is off by the same amount every day."""

    arm_com_shift_frac: tuple[float, float] = (0.0, 0.0)
    arm_inertia_err_frac: tuple[float, float] = (0.0, 0.0)
    unit_seed: int = 0


@dataclass(frozen=True)
class Randomisation:
    """Per-episode multiplicative ranges (uniform), drawn from the episode seed."""

    enabled: bool = True
    damping_scale: tuple[float, float] = (0.7, 1.3)
    frictionloss_scale: tuple[float, float] = (0.7, 1.3)
    armature_scale: tuple[float, float] = (0.8, 1.2)
    ripple_scale: tuple[float, float] = (0.5, 1.5)
    arm_link_mass_scale: tuple[float, float] = (0.95, 1.05)
    base_mass_scale: tuple[float, float] = (0.97, 1.03)
    ground_friction: tuple[float, float] = (0.8, 1.2)
    # the drives' wheel velocity loop is proportional only (τ = kv (ω* − ω)): a sustained load needs a
    # speed error, so the body creeps at F R² / (4 kv). kv (drive tuning, torque constant, supply
    # voltage) differs per episode, so no controller or compensation can learn one constant.
    wheel_kv_scale: tuple[float, float] = (0.6, 1.6)


@dataclass(frozen=True)
class SimConfig:
    figures: RobotFigures = field(default_factory=RobotFigures)
    passive: JointPassive = field(default_factory=JointPassive)
    gains: ServoGains = field(default_factory=ServoGains)
    motor: MotorEffects = field(default_factory=MotorEffects)
    sensors: SensorEffects = field(default_factory=SensorEffects)
    randomisation: Randomisation = field(default_factory=Randomisation)
    plant: PlantError = field(default_factory=PlantError)
    profile: str = "default"
    control_hz: int = CONTROL_HZ
    physics_dt_s: float = 0.001

    @property
    def substeps(self) -> int:
        return round(1.0 / (self.control_hz * self.physics_dt_s))

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2)

    def replace(self, **kw) -> SimConfig:
        return dataclasses.replace(self, **kw)

    @classmethod
    def ideal(cls) -> SimConfig:
        """No motor imperfections, no sensor noise, no randomisation (for physics checks)."""
        z6 = (0.0,) * 6
        return cls(
            motor=MotorEffects(
                arm_ripple_amp_nm=z6,
                leg_ripple_amp_nm=0.0,
                arm_deadzone_nm=z6,
                leg_deadzone_nm=0.0,
                tau_noise_frac=0.0,
                tau_noise_floor_nm=0.0,
                arm_tau_offset_sd_nm=0.0,
                leg_tau_offset_sd_nm=0.0,
                tau_gain_err_max=0.0,
            ),
            sensors=SensorEffects(
                encoder_counts_per_rev=0,
                joint_vel_noise_sd_rps=0.0,
                gyro_noise_sd_rps=0.0,
                gyro_bias_walk_rps_per_sqrt_s=0.0,
                acc_noise_sd_mps2=0.0,
                acc_bias_walk_mps2_per_sqrt_s=0.0,
                quat_noise_sd_rad=0.0,
            ),
            randomisation=Randomisation(enabled=False),
        )

    @classmethod
    def hard(cls) -> SimConfig:
        """A robot as unkind as a real one (sources for every magnitude in docs/sim.md, "Profiles")."""
        base = cls()
        jp, mc, sc = base.passive, base.motor, base.sensors
        return cls(
            profile="hard",
            passive=dataclasses.replace(jp, arm_frictionloss_nm=tuple(2.0 * f for f in jp.arm_frictionloss_nm)),
            motor=dataclasses.replace(
                mc,
                arm_load_friction_frac=(0.15, 0.15, 0.15, 0.10, 0.10, 0.10),
                arm_stribeck_ratio=1.5,
                stribeck_velocity_rps=0.02,
                friction_warmup_drop=(0.2, 0.4),
                arm_tau_offset_drift_sd_nm=0.1,
                thermal_tau_s=120.0,
                tau_cmd_from_measured=True,
            ),
            sensors=dataclasses.replace(
                sc, latency_ticks=1, latency_ticks_max=2, velocity_from_encoder=True, joint_vel_noise_sd_rps=0.0
            ),
            plant=PlantError(arm_com_shift_frac=(0.1, 0.3), arm_inertia_err_frac=(0.1, 0.3), unit_seed=0),
        )


PROFILES = {"default": SimConfig, "hard": SimConfig.hard}


def sim_profile(name: str) -> SimConfig:
    """The named sim profile (`--sim-profile`)."""
    if name not in PROFILES:
        raise ValueError(f"unknown sim profile {name!r}; choose from {', '.join(PROFILES)}")
    return PROFILES[name]()
