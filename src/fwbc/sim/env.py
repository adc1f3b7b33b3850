"""Gymnasium env of the bare scene: the robot on a floor, driven through the WBC at 200 Hz.

Action (10,): [vx m/s, vy m/s, ωz rad/s, arm joint targets (6) rad, gripper stroke m].
Observation (66,): the proprioception sample flattened in ProprioSample field order (t_s excluded).
Reward is 0 (this env exposes the embodiment; tasks define rewards). `info` carries ground truth.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from fwbc.control.wbc import WBC, WBCCommand
from fwbc.robot.interface import ProprioSample
from fwbc.sim.config import SimConfig
from fwbc.sim.recorder import fell_over
from fwbc.sim.robot_sim import SimRobot

OBS_FIELDS = (
    "arm_q",
    "arm_dq",
    "arm_tau_meas",
    "arm_tau_cmd",
    "gripper_q",
    "leg_q",
    "leg_dq",
    "leg_tau_meas",
    "steer_q",
    "wheel_dq",
    "imu_quat_wxyz",
    "imu_gyro",
    "imu_acc",
)


def flatten_sample(s: ProprioSample) -> np.ndarray:
    return np.concatenate([np.atleast_1d(np.asarray(getattr(s, f), dtype=np.float64)) for f in OBS_FIELDS])


class BareSceneEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(
        self,
        config: SimConfig | None = None,
        episode_seconds: float = 20.0,
        render_mode: str | None = None,
        image_px: int = 96,
    ):
        self.sim = SimRobot(config)
        self.wbc = WBC(figures=self.sim.cfg.figures)
        lim = self.wbc.base_limits
        lo_q = self.wbc.pr.model.lowerPositionLimit[self.wbc._q_arm]
        hi_q = self.wbc.pr.model.upperPositionLimit[self.wbc._q_arm]
        stroke = self.sim.cfg.figures.arm.finger_stroke_m
        self.action_space = gym.spaces.Box(
            np.concatenate([-lim, lo_q, [0.0]]), np.concatenate([lim, hi_q, [stroke]]), dtype=np.float64
        )
        n = len(flatten_sample(self.sim.reset(seed=0)))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), dtype=np.float64)
        self.max_ticks = int(episode_seconds * self.sim.control_hz)
        self.render_mode = render_mode
        self._renderer = None
        self._image_px = image_px

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        seed = int(self.np_random.integers(2**31)) if seed is None else seed
        self._s = self.sim.reset(seed=seed)
        self.wbc.reset()
        self._k = 0
        return flatten_sample(self._s), {}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action shape {a.shape}, expected {self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action is not finite: {a}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        cmd = WBCCommand(base_vel_cmd=a[:3], arm_q_target=a[3:9], gripper_q_target=float(a[9]))
        self.sim.write(self.wbc.step(self._s, cmd))
        self._s = self.sim.step()
        self._k += 1
        gt = self.sim.ground_truth()
        terminated = fell_over(gt.base_quat_wxyz, gt.base_pos_m[2])
        truncated = self._k >= self.max_ticks
        info = {"gt_tau_ext": gt.tau_ext_nm, "gt_wrench_ee": gt.wrench_ee, "gt_base_pos": gt.base_pos_m}
        return flatten_sample(self._s), 0.0, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.sim.model, self._image_px, self._image_px)
        self._renderer.update_scene(self.sim.data, camera="third")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
