"""The MuJoCo reference embodiment behind the `Robot` interface.

Physics runs at 1 kHz; the 200 Hz tick is `write` + `step` (5 physics steps). The joint drivers'
PD runs inside MuJoCo at every physics step (position/velocity actuators), the feed-forward
actuator carries the torque command plus the motor effects that are evaluated once per tick:
position-dependent ripple and the command dead zone (zero-order hold over the 5 ms, as a driver's
command interface would). Viscous damping, Coulomb friction (`frictionloss`) and rotor inertia
(`armature`) are MuJoCo's own joint dynamics; saturation is the joints' `actuatorfrcrange`.
"""

from __future__ import annotations

import math
from collections import deque

import mujoco
import numpy as np

from fwbc.robot.description import (
    ARM_JOINT_NAMES,
    EE_SITE,
    LEG_JOINT_NAMES,
    LEG_NAMES,
    STEER_JOINT_NAMES,
    WHEEL_JOINT_NAMES,
)
from fwbc.robot.interface import JointCommand, ProprioSample
from fwbc.robot.kinematics import leg_ik_sagittal
from fwbc.robot.mjcf import build_mjcf
from fwbc.sim.config import SimConfig
from fwbc.sim.ground_truth import GroundTruth, GroundTruthProbe, ee_wrench_to_xfrc

ARM_BODY_NAMES = [f"arm_link{i}" for i in range(1, 7)] + ["finger_left", "finger_right"]
HOME_ARM_Q_RAD = np.array([0.0, -1.1, 2.0, 0.0, -0.9, 0.0])


class SimRobot:
    """MuJoCo sim of the M20-class robot with arm. Implements `fwbc.robot.interface.Robot`."""

    def __init__(self, config: SimConfig | None = None, world_xml: str = "", equality_xml: str = ""):
        self.cfg = config or SimConfig()
        self.control_hz = self.cfg.control_hz
        self.xml = build_mjcf(self.cfg.figures, self.cfg.passive, self.cfg.gains, world_xml, equality_xml=equality_xml)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.model.opt.timestep = self.cfg.physics_dt_s
        self.data = mujoco.MjData(self.model)
        m = self.model
        jq = lambda names: np.array([m.joint(n).qposadr[0] for n in names])  # noqa: E731
        jd = lambda names: np.array([m.joint(n).dofadr[0] for n in names])  # noqa: E731
        act = lambda names: np.array([m.actuator(n).id for n in names])  # noqa: E731
        self.arm_qadr, self.arm_dadr = jq(ARM_JOINT_NAMES), jd(ARM_JOINT_NAMES)
        self.leg_qadr, self.leg_dadr = jq(LEG_JOINT_NAMES), jd(LEG_JOINT_NAMES)
        self.wheel_dadr = jd(WHEEL_JOINT_NAMES)
        self.wheel_qadr = jq(WHEEL_JOINT_NAMES)
        self.steer_qadr = jq(STEER_JOINT_NAMES)
        self.act_pd_steer = act([f"pd_{n}" for n in STEER_JOINT_NAMES])
        self.grip_qadr = m.joint("gripper_left").qposadr[0]
        self.grip_r_qadr = m.joint("gripper_right").qposadr[0]
        self.base_qadr = m.joint("base_free").qposadr[0]
        self.act_pd_arm = act([f"pd_{n}" for n in ARM_JOINT_NAMES])
        self.act_pd_leg = act([f"pd_{n}" for n in LEG_JOINT_NAMES])
        self.act_vel_wheel = act([f"vel_{n}" for n in WHEEL_JOINT_NAMES])
        self.act_ff_arm = act([f"ff_{n}" for n in ARM_JOINT_NAMES])
        self.act_ff_leg = act([f"ff_{n}" for n in LEG_JOINT_NAMES])
        self.act_gripper = m.actuator("pd_gripper").id
        self.arm_kp = np.array(self.cfg.gains.arm_kp_nm_per_rad)
        self.arm_kd = np.array(self.cfg.gains.arm_kd_nms_per_rad)
        self.leg_kp, self.leg_kd = self.cfg.gains.leg_kp_nm_per_rad, self.cfg.gains.leg_kd_nms_per_rad
        sens = lambda n: slice(
            m.sensor_adr[m.sensor(n).id], m.sensor_adr[m.sensor(n).id] + m.sensor_dim[m.sensor(n).id]
        )  # noqa: E731
        self.s_quat, self.s_gyro, self.s_acc = sens("imu_quat"), sens("imu_gyro"), sens("imu_acc")
        # concatenated index sets for the 18 servoed arm+leg joints and the sensed joints
        self._q18 = np.concatenate([self.arm_qadr, self.leg_qadr])
        self._d18 = np.concatenate([self.arm_dadr, self.leg_dadr])
        self._act_pd18 = np.concatenate([self.act_pd_arm, self.act_pd_leg])
        self._act_ff18 = np.concatenate([self.act_ff_arm, self.act_ff_leg])
        self._kp18 = np.concatenate([self.arm_kp, np.full(12, self.leg_kp)])
        self._kd18 = np.concatenate([self.arm_kd, np.full(12, self.leg_kd)])
        self._q_sensed = np.concatenate([self._q18, self.steer_qadr])
        self._d_sensed = np.concatenate([self._d18, self.wheel_dadr])
        self._q_for_vel = np.concatenate([self._q18, self.wheel_qadr])  # velocity_from_encoder: same order as _d_sensed
        cpr = self.cfg.sensors.encoder_counts_per_rev
        self._enc_lsb = 2 * np.pi / cpr if cpr > 0 else 0.0
        dt = 1.0 / self.control_hz
        self._gyro_walk_sd = self.cfg.sensors.gyro_bias_walk_rps_per_sqrt_s * np.sqrt(dt)
        self._acc_walk_sd = self.cfg.sensors.acc_bias_walk_mps2_per_sqrt_s * np.sqrt(dt)
        self.ee_site = m.site(EE_SITE).id
        self.hand_body = m.body("arm_link6").id
        self.probe = GroundTruthProbe(m, ARM_BODY_NAMES, self.arm_dadr, EE_SITE, "base", "base_free")
        self._all_dofs = np.concatenate([self.arm_dadr, self.leg_dadr, self.wheel_dadr])
        self._arm_body_ids = np.array([m.body(n).id for n in ARM_BODY_NAMES])
        self._base_body = m.body("base").id
        self._floor_geom = m.geom("floor").id if "floor" in [m.geom(i).name for i in range(m.ngeom)] else -1
        mc = self.cfg.motor  # the `hard` profile's per-tick friction (docs/sim.md "Profiles"); off by default
        self._dyn_friction = bool(
            any(mc.arm_load_friction_frac) or mc.arm_stribeck_ratio != 1.0 or any(mc.friction_warmup_drop)
        )
        self._apply_plant_error()
        self._nominal = {
            "body_ipos": m.body_ipos.copy(),
            "dof_damping": m.dof_damping.copy(),
            "dof_frictionloss": m.dof_frictionloss.copy(),
            "dof_armature": m.dof_armature.copy(),
            "body_mass": m.body_mass.copy(),
            "body_inertia": m.body_inertia.copy(),
            "geom_friction": m.geom_friction.copy(),
            "actuator_gainprm": m.actuator_gainprm.copy(),
            "actuator_biasprm": m.actuator_biasprm.copy(),
        }
        self.push_world_n = np.zeros(3)
        self.t_s = 0.0
        self.reset(seed=0)

    # ---- episode ----------------------------------------------------------------------------
    def reset(
        self,
        seed: int | None = None,
        arm_q: np.ndarray | None = None,
        base_xy_yaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> ProprioSample:
        m, d, cfg = self.model, self.data, self.cfg
        self.rng = np.random.default_rng(seed)
        for k, v in self._nominal.items():
            getattr(m, k)[:] = v
        self._randomise()
        mc = cfg.motor
        rs = cfg.randomisation
        rscale = self.rng.uniform(*rs.ripple_scale, 6 + 12) if rs.enabled else np.ones(18)
        self.ripple_amp = np.concatenate([np.array(mc.arm_ripple_amp_nm), np.full(12, mc.leg_ripple_amp_nm)]) * rscale
        self.ripple_phase = self.rng.uniform(0, 2 * np.pi, 18)
        self.deadzone = np.concatenate([np.array(mc.arm_deadzone_nm), np.full(12, mc.leg_deadzone_nm)])
        self.tau_offset = np.concatenate(
            [self.rng.normal(0, mc.arm_tau_offset_sd_nm, 6), self.rng.normal(0, mc.leg_tau_offset_sd_nm, 12)]
        )
        self.tau_gain = 1.0 + self.rng.uniform(-mc.tau_gain_err_max, mc.tau_gain_err_max, 18)
        self.gyro_bias = np.zeros(3)
        self.acc_bias = np.zeros(3)
        # the `hard` profile's effects (off by default: no random draws then, so default episodes are unchanged)
        self._arm_fc_ep = m.dof_frictionloss[self.arm_dadr].copy()  # this episode's Coulomb friction (randomised)
        self._fric_drop = float(self.rng.uniform(*mc.friction_warmup_drop)) if any(mc.friction_warmup_drop) else 0.0
        self._offset_drift = (
            self.rng.normal(0, mc.arm_tau_offset_drift_sd_nm, 6) if mc.arm_tau_offset_drift_sd_nm > 0 else np.zeros(6)
        )
        self._tau_offset_now = self.tau_offset.copy()
        lat = cfg.sensors.latency_ticks
        if cfg.sensors.latency_ticks_max is not None:
            lat = int(self.rng.integers(lat, cfg.sensors.latency_ticks_max + 1))
        self.latency_ticks = lat
        self._q_enc_prev = None
        self._held = None  # the sample the controller holds (tau_cmd_from_measured)

        mujoco.mj_resetData(m, d)
        x, y, yaw = base_xy_yaw
        d.qpos[self.base_qadr : self.base_qadr + 3] = [x, y, cfg.figures.nominal_base_height_m + 0.002]
        d.qpos[self.base_qadr + 3 : self.base_qadr + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        self.stance_leg_q = self.stance_leg_q_rad()
        d.qpos[self.leg_qadr] = self.stance_leg_q
        self.arm_q0 = HOME_ARM_Q_RAD.copy() if arm_q is None else np.asarray(arm_q, float)
        d.qpos[self.arm_qadr] = self.arm_q0
        d.qpos[self.grip_qadr] = d.qpos[self.grip_r_qadr] = cfg.figures.arm.finger_stroke_m
        self.push_world_n = np.zeros(3)
        self.t_s = 0.0
        self._delay: deque[ProprioSample] = deque(maxlen=self.latency_ticks + 1)
        self._tau_current_arm = np.zeros(6)
        # the drivers hold the initial pose from the first instant: the first sample's torques are
        # those of that command, not of an uncommanded (ctrl = 0) servo
        self.write(self.hold_command())
        mujoco.mj_forward(m, d)
        return self._observe()

    def stance_leg_q_rad(self, extension_m: float | None = None) -> np.ndarray:
        fig = self.cfg.figures
        ext = fig.nominal_leg_extension_m if extension_m is None else extension_m
        q = np.zeros(12)
        for i, _leg in enumerate(LEG_NAMES):
            hip, knee = leg_ik_sagittal(0.0, -ext, fig.legs.thigh_m, fig.legs.shank_m)
            q[3 * i : 3 * i + 3] = [0.0, hip, knee]
        return q

    def hold_command(self) -> JointCommand:
        return JointCommand(
            arm_q_des=self.arm_q0.copy(),
            arm_dq_des=np.zeros(6),
            arm_tau_ff=np.zeros(6),
            leg_q_des=self.stance_leg_q.copy(),
            leg_tau_ff=np.zeros(12),
            steer_q_des=np.zeros(4),
            wheel_dq_des=np.zeros(4),
            gripper_q_des=self.cfg.figures.arm.finger_stroke_m,
        )

    def _apply_plant_error(self) -> None:
        """The arm as built (PlantError), once per robot unit; per-episode randomisation comes on top."""
        pe, m = self.cfg.plant, self.model
        if not (any(pe.arm_com_shift_frac) or any(pe.arm_inertia_err_frac)):
            return
        rng = np.random.default_rng(10_007 + pe.unit_seed)
        for b in (m.body(f"arm_link{i}").id for i in range(1, 7)):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            reach = max(float(np.linalg.norm(m.body_ipos[b])), 0.02)
            m.body_ipos[b] += direction * reach * rng.uniform(*pe.arm_com_shift_frac)
            inertia = m.body_inertia[b] * (1.0 + rng.choice([-1.0, 1.0], 3) * rng.uniform(*pe.arm_inertia_err_frac, 3))
            for k in range(3):  # keep it a physical inertia (each principal moment ≤ the sum of the others)
                inertia[k] = min(inertia[k], inertia[(k + 1) % 3] + inertia[(k + 2) % 3])
            m.body_inertia[b] = inertia

    def _randomise(self) -> None:
        rs, m, rng = self.cfg.randomisation, self.model, self.rng
        if not rs.enabled:
            return
        n = len(self._all_dofs)
        m.dof_damping[self._all_dofs] *= rng.uniform(*rs.damping_scale, n)
        m.dof_frictionloss[self._all_dofs] *= rng.uniform(*rs.frictionloss_scale, n)
        m.dof_armature[self._all_dofs] *= rng.uniform(*rs.armature_scale, n)
        s = rng.uniform(*rs.arm_link_mass_scale, len(self._arm_body_ids))
        m.body_mass[self._arm_body_ids] *= s
        m.body_inertia[self._arm_body_ids] *= s[:, None]
        sb = rng.uniform(*rs.base_mass_scale)
        m.body_mass[self._base_body] *= sb
        m.body_inertia[self._base_body] *= sb
        if self._floor_geom >= 0:
            m.geom_friction[self._floor_geom, 0] *= rng.uniform(*rs.ground_friction)
        kv = self.cfg.gains.wheel_kv_nms_per_rad * rng.uniform(*rs.wheel_kv_scale)
        m.actuator_gainprm[self.act_vel_wheel, 0] = kv  # MuJoCo's velocity actuator: gain kv, bias −kv·ω
        m.actuator_biasprm[self.act_vel_wheel, 2] = -kv

    @property
    def wheel_kv_nms_per_rad(self) -> float:
        """This episode's wheel velocity-servo gain (privileged: only the sim knows it exactly)."""
        return float(self.model.actuator_gainprm[self.act_vel_wheel[0], 0])

    # ---- 200 Hz tick --------------------------------------------------------------------------
    def write(self, cmd: JointCommand) -> None:
        """Hand the drivers their set-points; motor effects for this tick are evaluated here."""
        d = self.data
        if self.cfg.motor.tau_cmd_from_measured and self._held is not None:
            h = self._held  # the controller computes its command from the sample it holds
            q, dq = np.concatenate([h.arm_q, h.leg_q]), np.concatenate([h.arm_dq, h.leg_dq])
        else:
            q, dq = d.qpos[self._q18], d.qvel[self._d18]
        q_des = np.concatenate([cmd.arm_q_des, cmd.leg_q_des])
        ff_cmd = np.concatenate([cmd.arm_tau_ff + self.arm_kd * cmd.arm_dq_des, cmd.leg_tau_ff])
        total = float(
            q_des @ q_des + ff_cmd @ ff_cmd + cmd.wheel_dq_des @ cmd.wheel_dq_des + cmd.steer_q_des @ cmd.steer_q_des
        )  # finite iff every element is
        if not (np.isfinite(total) and np.isfinite(cmd.gripper_q_des)):
            raise ValueError("JointCommand contains non-finite values")
        # the torque the driver is asked for at this tick (what a controller log would show)
        tau_cmd = self._kp18 * (q_des - q) - self._kd18 * dq + ff_cmd
        # dead zone: commands inside ±dz produce nothing, outside are shifted by dz
        dz_corr = -np.clip(tau_cmd, -self.deadzone, self.deadzone)
        self._ripple_now = self.ripple_amp * np.sin(self.cfg.motor.ripple_cycles_per_rad * q + self.ripple_phase)
        self._tau_cmd = tau_cmd
        ctrl = d.ctrl
        ctrl[self._act_pd18] = q_des
        ctrl[self.act_pd_steer] = cmd.steer_q_des
        ctrl[self.act_vel_wheel] = cmd.wheel_dq_des
        ctrl[self._act_ff18] = ff_cmd + dz_corr + self._ripple_now
        ctrl[self.act_gripper] = cmd.gripper_q_des
        if self._dyn_friction:
            self._update_arm_friction()

    def _warmup(self) -> float:
        """0 → 1 along the thermal warm-up curve of this episode."""
        return 1.0 - math.exp(-self.t_s / self.cfg.motor.thermal_tau_s)

    def _update_arm_friction(self) -> None:
        """Dry friction of the arm joints for this tick: Coulomb (warming lowers it) × the Stribeck
        breakaway at low speed + the load-dependent (gear-efficiency) part. MuJoCo's `frictionloss` is a
        constraint force, so stiction still holds exactly at rest."""
        mc, d = self.cfg.motor, self.data
        v = d.qvel[self.arm_dadr]
        coulomb = self._arm_fc_ep * (1.0 - self._fric_drop * self._warmup())
        stribeck = 1.0 + (mc.arm_stribeck_ratio - 1.0) * np.exp(-((v / mc.stribeck_velocity_rps) ** 2))
        load = np.asarray(mc.arm_load_friction_frac) * np.abs(d.qfrc_actuator[self.arm_dadr])
        self.model.dof_frictionloss[self.arm_dadr] = coulomb * stribeck + load

    def step(self) -> ProprioSample:
        d = self.data
        if np.any(self.push_world_n):
            self._apply_push()  # the COM→E lever moves with the arm
        mujoco.mj_step(self.model, d, nstep=self.cfg.substeps)
        self.t_s += 1.0 / self.control_hz
        return self._observe()

    def set_ee_push(self, force_world_n) -> None:
        """A scripted external force at E (world frame, N), held until changed; zero clears it."""
        f = np.asarray(force_world_n, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ValueError(f"push force must be 3 finite numbers (N), got {force_world_n!r}")
        self.push_world_n = f
        self._apply_push()

    def _apply_push(self) -> None:
        d = self.data
        d.xfrc_applied[self.hand_body] = ee_wrench_to_xfrc(
            d, self.hand_body, self.ee_site, np.concatenate([self.push_world_n, np.zeros(3)])
        )

    # ---- sensing ------------------------------------------------------------------------------
    def _observe(self) -> ProprioSample:
        s = self._measure()
        self._delay.append(s)
        self._held = self._delay[0]
        return self._held

    def _measure(self) -> ProprioSample:
        d, sc = self.data, self.cfg.sensors
        mc = self.cfg.motor
        z = self.rng.standard_normal(55)  # one draw per tick, sliced below (keeps the loop cheap)
        tau_motor = d.qfrc_actuator[self._d18]
        tau_current = tau_motor - self._ripple_now  # ripple is cogging: torque without current
        noise_sd = mc.tau_noise_frac * np.abs(tau_current) + mc.tau_noise_floor_nm
        if mc.arm_tau_offset_drift_sd_nm > 0:
            self._tau_offset_now[:6] = self.tau_offset[:6] + self._offset_drift * self._warmup()
        tau_meas = self.tau_gain * tau_current + self._tau_offset_now + z[0:18] * noise_sd
        self._tau_current_arm = tau_current[:6]  # for the sim-only oracle (`oracle_tau_free_meas`)
        self.gyro_bias += self._gyro_walk_sd * z[18:21]
        self.acc_bias += self._acc_walk_sd * z[21:24]
        # orientation-filter error: a small random rotation (first order, the angles are mrad)
        dq_noise = np.empty(4)
        dq_noise[0] = 1.0
        dq_noise[1:] = 0.5 * sc.quat_noise_sd_rad * z[24:27]
        dq_noise /= math.sqrt(float(dq_noise @ dq_noise))
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, d.sensordata[self.s_quat], dq_noise)
        q_all = d.qpos[self._q_sensed]
        if self._enc_lsb > 0:
            q_all = np.round(q_all / self._enc_lsb) * self._enc_lsb
        if sc.velocity_from_encoder:  # what a driver without a velocity channel reports: Δ(encoder) / Δt
            q_enc = d.qpos[self._q_for_vel]
            if self._enc_lsb > 0:
                q_enc = np.round(q_enc / self._enc_lsb) * self._enc_lsb
            prev = q_enc if self._q_enc_prev is None else self._q_enc_prev
            dq_all = (q_enc - prev) * self.control_hz + sc.joint_vel_noise_sd_rps * z[27:49]
            self._q_enc_prev = q_enc
        else:
            dq_all = d.qvel[self._d_sensed] + sc.joint_vel_noise_sd_rps * z[27:49]
        sd = d.sensordata
        return ProprioSample(
            t_s=self.t_s,
            arm_q=q_all[0:6],
            arm_dq=dq_all[0:6],
            arm_tau_meas=tau_meas[:6],
            arm_tau_cmd=self._tau_cmd[:6].copy(),
            gripper_q=float(d.qpos[self.grip_qadr]),
            leg_q=q_all[6:18],
            leg_dq=dq_all[6:18],
            leg_tau_meas=tau_meas[6:],
            steer_q=q_all[18:22],
            wheel_dq=dq_all[18:22],
            imu_quat_wxyz=quat,
            imu_gyro=sd[self.s_gyro] + self.gyro_bias + sc.gyro_noise_sd_rps * z[49:52],
            imu_acc=sd[self.s_acc] + self.acc_bias + sc.acc_noise_sd_mps2 * z[52:55],
        )

    def oracle_tau_free_meas(self, gt_tau_ext_nm: np.ndarray) -> np.ndarray:
        """Sim-only: the noise-free current reading the same motion would give without external load.

        The motor torque plus the external joint torque is what the free dynamics (with friction)
        demand for this motion; passed through the sensor model without its random noise. The
        oracle estimate is this minus `arm_tau_meas`: the physical limit set by sensor noise."""
        return self.tau_gain[:6] * (self._tau_current_arm + gt_tau_ext_nm) + self._tau_offset_now[:6]

    def ground_truth(self) -> GroundTruth:
        """Sim-only: the true external load on the arm and the true base state."""
        return self.probe.read(self.data)
