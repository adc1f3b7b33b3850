"""The one control loop (DESIGN.md §1): every episode — collection, recording, rollout, the
Gymnasium env, benchmarks and tests — runs through `ControlLoop`.

One 200 Hz tick:
  sample s (from the robot) → estimator → descriptor + buffer (the policy's force history) →
  [15 Hz frame: observation for the actor] → actor → u_nom → compensation chain (generator +
  shaper, fed the estimate and its real age) → WBC → robot.write → task physics / stages (sim) →
  subscribers (episode log, …) → robot.step → next sample.

The loop talks to the robot through the `Robot` interface only (`write`, `step`). What only a
simulator has — ground truth, task physics and stages, cameras — is passed in explicitly
(`world=` the SimRobot, `task=`, `cameras=`) and is optional, so a real driver can replace the sim.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fwbc.compensation.chain import ChainOutput, CompensationChain
from fwbc.control.wbc import WBC
from fwbc.data.collect import GripperHeldLatch
from fwbc.interaction import ContactDescriptor, InteractionBuffer
from fwbc.interaction.buffer import History
from fwbc.robot.interface import POLICY_HZ, JointCommand, ProprioSample
from fwbc.runtime.actors import TickCommand
from fwbc.runtime.observation import Cameras, PolicyObservation, policy_state
from fwbc.sim.tasks.base import N_STAGES, StageTracker

# off: u_nom straight to the WBC · on: the learned chain fed the live estimate · gt: the learned
# chain fed the true load · support: the demonstrator's privileged body support (fwbc.compensation.support)
COMPENSATION_MODES = ("off", "on", "gt", "support")
COS_45 = math.cos(math.radians(45))


def fell_over(base_quat_wxyz: np.ndarray, base_z_m: float | None = None) -> bool:
    """Tilt beyond 45° or (when the height is known) the body down near the floor."""
    _, x, y, _ = np.asarray(base_quat_wxyz, float).tolist()
    up_z = 1 - 2 * (x * x + y * y)  # z component of the body's z axis
    return bool(up_z < COS_45 or (base_z_m is not None and float(base_z_m) < 0.2))


@dataclass
class Estimate:
    """The interaction estimate of one tick (gt convention, arm joints)."""

    tau_ext_nm: np.ndarray  # (6,), NaN when invalid
    alpha: float
    valid: bool
    sample_t_s: float  # time of the sample it was made from
    age_s: float  # loop time minus sample time
    error: str = ""  # why it is invalid ("" when valid)


@dataclass
class TickData:
    """What subscribers see at each tick (after the command is written, before the robot steps)."""

    k: int
    t_s: float  # loop time
    sample: ProprioSample
    command: TickCommand
    jc: JointCommand
    base_cmd_exec: np.ndarray  # (3,) what the WBC executed (after compensation and its clipping)
    estimate: Estimate | None
    comp: ChainOutput | None
    gt: object | None  # sim ground truth (fwbc.sim.ground_truth.GroundTruth) or None
    stage: int
    conditions: np.ndarray | None
    obs: PolicyObservation | None  # set on the ticks that start a 15 Hz frame
    event: str = ""  # what went wrong / was done this tick ("" when nothing)


@dataclass
class LoopResult:
    n_ticks: int
    n_frames: int
    stage: int
    stage_times_s: list[float]  # loop time at which each completed stage was reached
    fell: bool
    sim_s: float
    wall_s: float
    events: list[tuple[float, str]] = field(default_factory=list)


class ControlLoop:
    def __init__(
        self,
        robot,
        wbc: WBC,
        actor,
        *,
        world=None,
        task=None,
        estimator=None,
        chain: CompensationChain | None = None,
        compensation: str = "off",
        cameras: Cameras | None = None,
        frames: bool = False,
        subscribers: Sequence = (),
        task_text: str = "",
        stop_at_success: bool = False,
        policy_hz: int = POLICY_HZ,
        profile: bool = False,
        imu_frozen_ticks: int = 3,
    ):
        if compensation not in COMPENSATION_MODES:
            raise ValueError(f"compensation must be one of {COMPENSATION_MODES}, got {compensation!r}")
        if compensation in ("on", "gt") and chain is None:
            raise ValueError(f"compensation={compensation!r} needs a CompensationChain")
        if compensation in ("gt", "support") and world is None:
            raise ValueError(f"compensation={compensation!r} needs the simulator's ground truth (world=)")
        self.robot, self.wbc, self.actor = robot, wbc, actor
        self.world, self.task, self.est, self.chain = world, task, estimator, chain
        if compensation == "support":
            from fwbc.compensation.support import BodySupport

            self.support = BodySupport(world, wbc)
        self.compensation, self.cameras, self.frames = compensation, cameras, frames
        self.subscribers = list(subscribers)
        self.task_text = task_text or getattr(task, "text", "")
        self.stop_at_success = stop_at_success
        self.control_hz = int(robot.control_hz)
        self.ticks_per_frame = self.control_hz / policy_hz
        self.figures = wbc.fig
        # per-tick wall time of each part (s), when profiling (benchmarks/runtime_speed.py)
        self.profile = profile
        # a real IMU's noise never repeats a reading exactly: this many identical ones in a row = frozen
        self.imu_frozen_ticks = imu_frozen_ticks
        self.timing: dict[str, list[float]] = {}

    # ---- episode -----------------------------------------------------------------------------
    def reset(self, first_sample: ProprioSample) -> None:
        """Start an episode from the robot's first sample (the robot and the task are reset by the
        caller, which knows how: seeds, start poses)."""
        self.s = first_sample
        self.k = 0
        self.n_frames = 0
        self.wbc.reset()
        if self.est is not None:
            self.est.reset()
        if self.chain is not None:
            self.chain.reset()
        if self.compensation == "support":
            self.support.reset()
        self.est_desc, self.gt_desc = ContactDescriptor(), ContactDescriptor()
        self.est_buf, self.gt_buf = InteractionBuffer(), InteractionBuffer()
        self.tracker = StageTracker()
        self.stage_times: list[float] = []
        self.prev_nom = np.zeros(3)  # the actor's previous nominal base command (observation.state)
        self.memory_latch = GripperHeldLatch()  # the memory features, updated on every frame
        self.last_sample_t = -math.inf
        self.last_estimate: Estimate | None = None
        self._imu_prev, self._imu_same = None, 0
        self.fell = False
        self.events: list[tuple[float, str]] = []
        self._wall0 = time.perf_counter()
        parts = ("estimate", "ground_truth", "render", "actor", "compensation", "wbc", "task", "log", "physics")
        self.timing = {k: [] for k in parts}
        for sub in self.subscribers:
            sub.on_episode_start(self)

    @property
    def t_s(self) -> float:
        return self.k / self.control_hz

    @staticmethod
    def age_s(t_now: float, sample_t_s: float) -> float:
        """Loop time minus sample time; rounding noise of the two clocks (< 1 µs) is not an age."""
        age = t_now - sample_t_s
        return 0.0 if abs(age) < 1e-6 else age

    # ---- pieces of a tick ----------------------------------------------------------------------
    def _imu_frozen(self, s: ProprioSample) -> bool:
        imu = (s.imu_quat_wxyz.tobytes(), s.imu_gyro.tobytes(), s.imu_acc.tobytes())
        self._imu_same = self._imu_same + 1 if imu == self._imu_prev else 0
        self._imu_prev = imu
        return self._imu_same >= self.imu_frozen_ticks

    def _estimate(self, s: ProprioSample, fresh: bool, t_now: float, imu_frozen: bool = False) -> Estimate | None:
        if self.est is None:
            return None
        if fresh and imu_frozen:  # the estimator's inputs are not trustworthy: invalid, state untouched
            e = Estimate(np.full(6, np.nan), math.nan, False, s.t_s, self.age_s(t_now, s.t_s), "IMU frozen")
            self.last_estimate = e
            return e
        if not fresh:  # a repeated sample: no new estimate, the last one ages
            e = self.last_estimate
            if e is None:
                return None
            return Estimate(e.tau_ext_nm, e.alpha, e.valid, e.sample_t_s, self.age_s(t_now, e.sample_t_s), e.error)
        try:
            o = self.est.step(s)
            tau, alpha, valid, err = np.asarray(o.tau_ext_nm, float), float(o.alpha), bool(o.valid), ""
            if valid and not (tau.shape == (6,) and np.all(np.isfinite(tau))):
                valid, err = False, "estimator output not finite"
            elif not valid:
                err = "estimator input invalid"
        except Exception as ex:  # a crashed estimator marks the estimate invalid; the loop goes on
            tau, alpha, valid, err = np.full(6, np.nan), math.nan, False, f"estimator raised {type(ex).__name__}: {ex}"
        if not valid:
            tau = np.full(6, np.nan)
        e = Estimate(tau, alpha, valid, s.t_s, self.age_s(t_now, s.t_s), err)
        self.last_estimate = e
        return e

    def _history(self, buf: InteractionBuffer, desc: ContactDescriptor, t_s: float, tau, fresh: bool) -> None:
        if not fresh:
            return
        d, ok = desc.step(tau)
        buf.append(t_s, d if ok else np.full(2, np.nan))

    def observation(self, s: ProprioSample, k: int) -> PolicyObservation:
        """The policy's inputs now (the dataset frame's inputs, built from the live robot)."""
        images = self.cameras.render(self.world.data) if self.cameras is not None else {}
        hist_gt: History | None = self.gt_buf.history_at(s.t_s) if self.world is not None else None
        hist_est: History | None = self.est_buf.history_at(s.t_s) if self.est is not None else None
        state = policy_state(s, self.prev_nom, self.figures)
        memory = self.memory_latch.update(s.gripper_q, self.prev_nom)
        return PolicyObservation(s.t_s, k, state, self.task_text, images, hist_gt, hist_est, memory)

    # ---- one tick ----------------------------------------------------------------------------
    def tick(self) -> bool:
        """Run one 200 Hz tick; False when the episode is over."""
        self.begin_tick()
        return self.end_tick()

    def begin_tick(self) -> PolicyObservation | None:
        """First half of a tick: estimate, histories and (on a 15 Hz frame) the observation.
        Returns the observation when this tick starts a frame and one is built."""
        s, k, t_now = self.s, self.k, self.t_s
        clock = time.perf_counter
        t0 = clock()
        event = ""
        fresh = s.t_s > self.last_sample_t
        imu_frozen = False
        if fresh:
            self.last_sample_t = s.t_s
            imu_frozen = self._imu_frozen(s)
        else:
            event = "repeated sample" if s.t_s == self.last_sample_t else "out-of-order sample"
        est = self._estimate(s, fresh, t_now, imu_frozen)
        if est is not None:
            self._history(self.est_buf, self.est_desc, s.t_s, est.tau_ext_nm, fresh)
            if est.error:
                event = est.error
        t_est = clock()
        gt = self.world.ground_truth() if self.world is not None else None
        if gt is not None:
            self._history(self.gt_buf, self.gt_desc, s.t_s, gt.tau_ext_nm, fresh)
        t1 = clock()
        obs = None
        self.frame_due = k >= self.n_frames * self.ticks_per_frame
        if self.frame_due and (self.frames or getattr(self.actor, "needs_observation", False)):
            if hasattr(self.task, "update_visuals") and self.cameras is not None:
                self.task.update_visuals(self.world)
            obs = self.observation(s, k)
        if self.frame_due:
            self.n_frames += 1
        self._pending = (est, gt, obs, event)
        if self.profile:
            self.timing["estimate"].append(t_est - t0)  # estimator, descriptor, buffer
            self.timing["ground_truth"].append(t1 - t_est)  # sim only: true load, its descriptor and buffer
            self.timing["render"].append(clock() - t1)  # the observation (cameras) on frame ticks
        return obs

    def end_tick(self) -> bool:
        """Second half: actor → compensation → WBC → write → task → subscribers → step."""
        s, k, t_now = self.s, self.k, self.t_s
        est, gt, obs, event = self._pending
        clock = time.perf_counter
        t0 = clock()
        tc = self.actor.tick(k, t_now, s, obs)
        t1 = clock()
        cmd = tc.cmd
        comp = None
        if self.compensation != "off":
            u_nom = np.asarray(cmd.base_vel_cmd, np.float64).copy()
            if self.compensation == "support":
                comp = self.support.step(u_nom, gt)
            elif self.compensation == "gt":
                comp = self.chain.step_estimate(s, u_nom, gt.tau_ext_nm, True, self.age_s(t_now, s.t_s), t_now)
            elif est is None:
                comp = self.chain.step_estimate(s, u_nom, np.full(6, np.nan), False, math.inf, t_now)
            else:
                comp = self.chain.step_estimate(s, u_nom, est.tau_ext_nm, est.valid, est.age_s, t_now)
            cmd.base_vel_cmd = comp.u_exec
        t2 = clock()
        jc = self.wbc.step(s, cmd)
        self.robot.write(jc)
        t3 = clock()
        conditions = None
        if self.task is not None and self.world is not None:
            self.task.step_physics(self.world)
            conditions = self.task.stage_conditions(self.world)
            before = self.tracker.completed
            self.tracker.update(conditions)
            self.stage_times += [t_now] * (self.tracker.completed - before)
        event = "; ".join(
            e for e in (getattr(self.robot, "last_event", ""), event, getattr(self.actor, "last_event", "")) if e
        )
        if event:
            self.events.append((t_now, event))
        t4 = clock()
        stage = self.tracker.completed
        data = TickData(k, t_now, s, tc, jc, self.wbc.last_exec.copy(), est, comp, gt, stage, conditions, obs, event)
        for sub in self.subscribers:
            sub.on_tick(data)
        self.prev_nom = np.asarray(tc.base_cmd_nom, np.float64).copy()
        t5 = clock()
        self.s = self.robot.step()
        self.k += 1
        if self.profile:
            tm = self.timing
            tm["actor"].append(t1 - t0)
            tm["compensation"].append(t2 - t1)
            tm["wbc"].append(t3 - t2)
            tm["task"].append(t4 - t3)
            tm["log"].append(t5 - t4)
            tm["physics"].append(clock() - t5)
        if gt is not None:
            self.fell = fell_over(gt.base_quat_wxyz, gt.base_pos_m[2])
        else:
            self.fell = fell_over(self.s.imu_quat_wxyz)
        if self.fell:
            return False
        if getattr(self.actor, "done", False):
            return False
        return not (self.stop_at_success and self.tracker.completed == N_STAGES)

    def run(self, max_ticks: int, progress: bool = False, desc: str = "episode") -> LoopResult:
        from tqdm import tqdm

        bar = tqdm(total=max_ticks, desc=desc, unit="tick", disable=not progress, mininterval=1.0)
        while self.k < max_ticks:
            going = self.tick()
            bar.update(1)
            if not going:
                break
        bar.close()
        return self.finish()

    def finish(self) -> LoopResult:
        res = LoopResult(
            n_ticks=self.k,
            n_frames=self.n_frames,
            stage=self.tracker.completed,
            stage_times_s=list(self.stage_times),
            fell=self.fell,
            sim_s=self.k / self.control_hz,
            wall_s=time.perf_counter() - self._wall0,
            events=list(self.events),
        )
        for sub in self.subscribers:
            sub.on_episode_end(self, res)
        return res
