"""The Gymnasium env is the task env: a task (door, door_no_closer, wipe, pick_place) run through the
one control loop, with the policy's own observation and action spaces, at the policy's 15 Hz.

- Action (16,) float32: the dataset's `action` (`ACTION_NAMES`; dims 10–15, the E pose, restate the
  arm targets and are not executed). One step = one 15 Hz frame (13–14 ticks of 200 Hz); the action
  is interpolated from the previous one over the frame.
- Observation (dict): `pixels` {camera: (N, N, 3) uint8}, `agent_pos` (16,) = `observation.state`,
  `force_history` (13, 2) and `force_history_mask` (13,) = the estimated (HSR-Force) or ground-truth
  descriptor history, as `force_source` says (LeRobot's env wrapper maps them to `observation.*`).
- Reward: the number of stages completed so far (0–5); terminated at stage 5 or a fall, truncated at
  the task's time limit; `info`: stage, stage names, `is_success`, fell, task metrics.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from fwbc.robot.interface import POLICY_HZ
from fwbc.runtime.actors import ExternalActor
from fwbc.runtime.episode import hold_action, start_task
from fwbc.runtime.loop import ControlLoop
from fwbc.runtime.observation import CAMERAS, N_ACTION, N_STATE, Cameras, PolicyObservation
from fwbc.runtime.tasks import MANIPULATION_TASKS, make_task
from fwbc.sim.config import SimConfig


class TaskEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(
        self,
        task: str = "door",
        image_px: int = 64,
        cameras: tuple[str, ...] = CAMERAS,
        force_source: str = "estimated",
        compensation: str = "off",
        variant: str = "",
        max_seconds: float | None = None,
        render_mode: str | None = None,
        config: SimConfig | None = None,
    ):
        if task not in MANIPULATION_TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(MANIPULATION_TASKS)}")
        if force_source not in ("estimated", "gt", "none"):
            raise ValueError(f"force_source must be estimated, gt or none, got {force_source!r}")
        self.task_name, self.image_px, self.camera_names = task, int(image_px), tuple(cameras)
        self.force_source, self.compensation, self.variant = force_source, compensation, variant
        self.max_seconds, self.render_mode, self.cfg = max_seconds, render_mode, config
        self.action_space = gym.spaces.Box(-np.inf, np.inf, (N_ACTION,), dtype=np.float32)
        px = (self.image_px, self.image_px, 3)
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": gym.spaces.Dict({c: gym.spaces.Box(0, 255, px, dtype=np.uint8) for c in self.camera_names}),
                "agent_pos": gym.spaces.Box(-np.inf, np.inf, (N_STATE,), dtype=np.float32),
                "force_history": gym.spaces.Box(-np.inf, np.inf, (13, 2), dtype=np.float32),
                "force_history_mask": gym.spaces.MultiBinary(13),
            }
        )
        self._loop: ControlLoop | None = None
        self._cams: Cameras | None = None
        self._obs: PolicyObservation | None = None
        probe, _ = make_task(task, 0, 0, variant)
        self.task_description = probe.text  # LeRobot's eval reads these before the first reset
        self._max_episode_steps = int(np.ceil((max_seconds or probe.max_seconds) * POLICY_HZ))

    # ---- gym API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        seed = int(self.np_random.integers(2**31)) if seed is None else int(seed)
        self.close()
        task, _, sim, wbc, s = start_task(self.task_name, seed, 0, self.variant, self.cfg)
        chain = est = None
        if self.compensation != "off" or self.force_source == "estimated":
            from fwbc.compensation.chain import CompensationChain

            chain = CompensationChain.shipped()
            est = chain.est
        self._cams = Cameras(sim.model, self.image_px, self.camera_names)
        stroke = sim.cfg.figures.arm.finger_stroke_m
        self._actor = ExternalActor(wbc, stroke)
        self._actor.reset(hold_action(s, wbc, stroke))
        self._loop = ControlLoop(
            sim,
            wbc,
            self._actor,
            world=sim,
            task=task,
            estimator=est,
            chain=chain if self.compensation != "off" else None,
            compensation=self.compensation,
            cameras=self._cams,
            frames=True,
            stop_at_success=True,
        )
        self._loop.reset(s)
        self._task, self._sim = task, sim
        self.task_description = task.text
        self._max_ticks = int((self.max_seconds or task.max_seconds) * sim.control_hz)
        self._obs = self._loop.begin_tick()
        return self._to_gym(self._obs), self._info()

    def step(self, action):
        if self._loop is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (N_ACTION,):
            raise ValueError(f"action shape {a.shape}, expected ({N_ACTION},)")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action is not finite: {a}")
        loop = self._loop
        self._actor.set_action(a, loop.t_s)
        going = loop.end_tick()
        while going and loop.k < self._max_ticks:
            obs = loop.begin_tick()
            if loop.frame_due:
                self._obs = obs
                break
            going = loop.end_tick()
        terminated = not going
        truncated = going and loop.k >= self._max_ticks
        if not going or truncated:  # the last frame: observe the state the episode ended in
            self._obs = loop.observation(loop.s, loop.k)
        info = self._info()
        return self._to_gym(self._obs), float(info["stage"]), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._obs is None:
            return None
        return self._obs.images.get("third")

    def close(self):
        if self._cams is not None:
            self._cams.close()
            self._cams = None
        self._loop = None

    # ---- helpers ------------------------------------------------------------------------------
    def _info(self) -> dict:
        loop = self._loop
        stage = loop.tracker.completed
        return {
            "stage": stage,
            "stage_names": list(self._task.stage_names[:stage]),
            "is_success": stage == 5,
            "fell": loop.fell,
            "t_s": loop.t_s,
            "metrics": self._task.metrics(),
        }

    def _to_gym(self, o: PolicyObservation) -> dict:
        h = {"estimated": o.interaction_est, "gt": o.interaction_gt}.get(self.force_source)
        values = np.zeros((13, 2), np.float32) if h is None else h.values.astype(np.float32)
        mask = np.zeros(13, np.int8) if h is None else h.mask.astype(np.int8)
        return {
            "pixels": {c: o.images[c] for c in self.camera_names},
            "agent_pos": o.state.astype(np.float32),
            "force_history": values,
            "force_history_mask": mask,
        }
