"""Actors: who decides what the robot does. The loop asks an actor once per tick for that tick's
command; a 15 Hz actor (a policy) answers from the action chunk it is executing and is handed a
`PolicyObservation` on the ticks that start a 15 Hz frame.

- `OperatorActor`: the scripted hybrid position–force operator (data collection): one 16-D action
  per 15 Hz frame, executed like a policy's (`FrameActions`); `ReplayActor` re-executes recorded
  actions; `ScenarioActor` runs an estimator recording's 200 Hz script.
- `PolicyActor`: a pi05_force checkpoint (local) or any `infer(obs) -> chunk` callable (remote).
- `ChunkExecutor`: chunks → one action per 200 Hz tick, time-aligned and interpolated.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from fwbc.control.action import executed_action
from fwbc.control.wbc import WBC, WBCCommand
from fwbc.data.collect import ACTION_NAMES
from fwbc.robot.interface import CONTROL_DT_S, POLICY_HZ, ProprioSample
from fwbc.runtime.observation import N_ACTION, PolicyObservation, policy_batch
from fwbc.runtime.spec import PolicySpec, PolicySpecError, check_compatible

BASE_DIMS = slice(7, 10)  # the nominal base command (vx, vy, ωz) in the 16-D action
ARM_DIMS = slice(0, 6)  # the arm joint targets (rad) in the 16-D action
GRIPPER_DIM = 6  # the gripper stroke target (m) in the 16-D action
EE_DIMS = slice(10, 16)  # the E pose in B the arm targets give (m, axis-angle rad) in the 16-D action
# where the executed arm joint targets come from: the chunk's joint targets (`never`), or the chunk's
# E pose through the WBC's IK (`always`, or `until_held`: while the loop's gripper_held memory reads
# 0 at the chunk's observation — free-space reaching from the pose, contact from the joint targets)
ARM_FROM_POSE_MODES = ("never", "until_held", "always")
ARM_FROM_POSE_IK_ITERATIONS = 10  # per action, warm-started from the previous one (≤ 1e-4 rad off on the test's reach)


@dataclass
class TickCommand:
    cmd: WBCCommand  # cmd.base_vel_cmd: what goes to the compensation chain (or the WBC when it is off)
    base_cmd_nom: np.ndarray  # (3,) the task-level base command (before any body support)
    phase: str = "policy"
    force_intent_b: np.ndarray = field(default_factory=lambda: np.zeros(3))  # metadata only
    action_source: str = ""  # "chunk <id> @ <index>" / "hold: …" (logged)
    action: np.ndarray | None = None  # (16,) the 15 Hz action set on this tick (frame actors), else None


def hold_action(s: ProprioSample, wbc: WBC, stroke_m: float) -> np.ndarray:
    """The action that holds the robot where it is: arm at its measured pose, gripper as it is, base still."""
    grip = float(np.clip(s.gripper_q, 0, stroke_m))
    return executed_action(np.asarray(s.arm_q, float), grip, np.zeros(3), wbc).astype(np.float64)


class FrameActions:
    """One action per 15 Hz frame, reached by the end of the frame: linearly interpolated from the
    action being executed when it is set (a 1-step chunk per frame). The execution of the scripted
    operator, of a replayed episode and of the Gymnasium env's actions."""

    def __init__(self, hold_action: np.ndarray, fps: float = POLICY_HZ):
        self.fps = float(fps)
        self.reset(hold_action)

    def reset(self, hold_action: np.ndarray) -> None:
        self.prev = self.next = np.asarray(hold_action, np.float64).copy()
        self.t0, self.t1 = 0.0, 1.0 / self.fps

    def set_action(self, a: np.ndarray, t_s: float) -> None:
        self.prev, self.next = self.current(t_s), np.asarray(a, np.float64).copy()
        self.t0, self.t1 = t_s, t_s + 1.0 / self.fps

    def current(self, t_s: float) -> np.ndarray:
        w = min(max((t_s - self.t0) / (self.t1 - self.t0), 0.0), 1.0)
        return (1 - w) * self.prev + w * self.next


class _FrameActor:
    """What the operator and a replay share: one action per 15 Hz frame through `FrameActions`,
    holding where the robot is until the first frame (reset at each episode's first tick)."""

    needs_observation = True  # only to know the frame ticks

    def __init__(self, wbc: WBC):
        self.wbc, self.stroke_m = wbc, wbc.fig.arm.finger_stroke_m
        self.frames: FrameActions | None = None
        self.n = 0

    def _start(self, k: int, s: ProprioSample) -> None:
        if self.frames is None or k == 0:
            self.frames = FrameActions(hold_action(s, self.wbc, self.stroke_m))
            self.n = 0

    def _command(self, t_s: float, action, phase: str, force: np.ndarray, source: str) -> TickCommand:
        if action is not None:
            self.frames.set_action(action, t_s)
            self.n += 1
        cmd = action_to_command(self.frames.current(t_s), self.wbc, self.stroke_m)
        return TickCommand(cmd, cmd.base_vel_cmd.copy(), phase, force, f"{source} {self.n - 1}", action)


class OperatorActor(_FrameActor):
    """The scripted operator as a 15 Hz actor: on each frame it returns one action (`Operator.act`),
    stored as float32 exactly as the dataset holds it, and executed like any 15 Hz action
    (`FrameActions` → `action_to_command` → WBC), so replaying the recorded actions reproduces the
    episode (it reads privileged sim state, as a human would see)."""

    def __init__(self, operator, sim, wbc: WBC):
        super().__init__(wbc)
        self.op, self.sim = operator, sim
        self.phase, self.force = "free", np.zeros(3)

    @property
    def done(self) -> bool:
        return self.op.done

    def tick(self, k: int, t_s: float, s: ProprioSample, obs: PolicyObservation | None) -> TickCommand:
        self._start(k, s)
        action = None
        if obs is not None:
            out = self.op.act(s.t_s, s, self.sim)
            action = np.asarray(out.action, np.float32)
            self.phase, self.force = out.phase, np.asarray(out.force_intent_b, float)
        return self._command(t_s, action, self.phase, self.force, "operator")


GRIPPER_TARGET = ACTION_NAMES.index("gripper_target")  # one finger's stroke target (m), 0 = closed
PRESSING_N = 1.0  # the operator presses while its force intent exceeds this (N): where press noise acts


@dataclass(frozen=True)
class NoiseInjection:
    """DART (Laskey et al. 2017): the operator demonstrates while its *executed* command carries
    temporally correlated noise and the recorded action is its clean command, so the data holds the
    operator's corrections from states just off its own path, labelled by its own state machine (the
    arm label is its plan, which starts from its own last command, not from the perturbed arm).
    Per dimension an Ornstein–Uhlenbeck process (s.d. `arm_rad` on each joint target, `base_mps` on
    vx and vy, `yaw_rps` on ωz, correlation time `tau_s`), gated in blocks of `block_s` that are on
    with probability `duty` (the clean blocks let the operator's convergence checks pass), and only in
    the operator's free-motion phase (never during contact, where the task's force is the point).
    `close_p`: the probability that a block that is on also closes the executed gripper (one finger's
    target 0) for its length — an early close, so that the data hold a gripper closed on air and the
    operator's open label from there (the learned door policies close next to the bar and never reopen:
    docs/policy.md); 0 by default, and then no random number is drawn for it (earlier DART folders
    stay reproducible). `press_n`: the s.d. (N) of an extra force intent along the operator's own
    force intent, executed as its virtual target (Kp⁻¹Jᵀf, as the operator's force) in the blocks
    that are on, only while the operator presses (|f| > 1 N): the hand then presses harder or softer
    than the operator means, and the operator's feel corrects its own depth from there, so the data
    hold the corrections from the over- and under-pressing that the learned wiping policies show
    (presses of 35–151 N where the operator holds 18 N: docs/policy.md). Its own OU process, drawn
    only when asked for, as `close`."""

    arm_rad: float = 0.0
    base_mps: float = 0.0
    yaw_rps: float = 0.0
    tau_s: float = 0.5
    block_s: float = 1.0
    duty: float = 0.5
    close_p: float = 0.0
    press_n: float = 0.0

    FIELDS = {  # spec name → field
        "arm": "arm_rad",
        "base": "base_mps",
        "yaw": "yaw_rps",
        "tau": "tau_s",
        "block": "block_s",
        "duty": "duty",
        "close": "close_p",
        "press": "press_n",
    }

    @classmethod
    def parse(cls, spec: str) -> NoiseInjection:
        """'arm=0.04,base=0.05,yaw=0.1[,tau=0.5,block=1,duty=0.5]' → NoiseInjection; '' → none."""
        kw = {}
        for part in filter(None, (p.strip() for p in spec.split(","))):
            name, _, value = part.partition("=")
            if name not in cls.FIELDS or not value:
                raise ValueError(f"--inject-noise: {part!r} is not one of {', '.join(f'{k}=X' for k in cls.FIELDS)}")
            kw[cls.FIELDS[name]] = float(value)
        out = cls(**kw)
        if not all(math.isfinite(v) for v in kw.values()):
            raise ValueError(f"--inject-noise: values must be finite, got {spec!r}")
        if min(out.arm_rad, out.base_mps, out.yaw_rps, out.press_n) < 0 or not (out.tau_s > 0 and out.block_s > 0):
            raise ValueError(f"--inject-noise: s.d.s must be ≥ 0 and tau, block > 0, got {spec!r}")
        if not (0 <= out.duty <= 1 and 0 <= out.close_p <= 1):
            raise ValueError(f"--inject-noise: duty and close must be in [0, 1], got {out.duty}, {out.close_p}")
        return out

    @property
    def active(self) -> bool:
        return self.duty > 0 and max(self.arm_rad, self.base_mps, self.yaw_rps, self.close_p, self.press_n) > 0

    @property
    def perturbs_free_motion(self) -> bool:
        """Noise off the operator's free-motion path (arm, base, yaw, early closes), not only in its press."""
        return self.duty > 0 and max(self.arm_rad, self.base_mps, self.yaw_rps, self.close_p) > 0

    def spec(self) -> str:
        """The settings as `parse` reads them; `close` and `press` only when set (earlier folders' specs
        unchanged)."""
        optional = {"close": self.close_p, "press": self.press_n}
        items = [(k, v) for k, v in self.FIELDS.items() if optional.get(k, 1.0) > 0]
        return ",".join(f"{k}={getattr(self, v):g}" for k, v in items)


class NoisyOperatorActor(OperatorActor):
    """The operator with DART noise on what is executed (`NoiseInjection`); the recorded action
    (`TickCommand.action`) is the operator's clean one. Deterministic per `seed`."""

    def __init__(self, operator, sim, wbc: WBC, noise: NoiseInjection, seed: int | list[int]):
        super().__init__(operator, sim, wbc)
        self.noise, self.rng = noise, np.random.default_rng(seed)
        self.sd = np.zeros(N_ACTION)
        self.sd[0:6], self.sd[7:9], self.sd[9] = noise.arm_rad, noise.base_mps, noise.yaw_rps
        self.decay = math.exp(-1.0 / (POLICY_HZ * noise.tau_s))
        self.ou = np.zeros(N_ACTION)
        self.gate, self.block_end_s, self.block_on, self.block_closes = 0.0, -1.0, False, False
        self.press_ou, self.press_gate = 0.0, 0.0

    def _press_offset(self, arm_target: np.ndarray, force_b: np.ndarray) -> np.ndarray:
        """This frame's joint-target offset (rad) for the extra force intent (`NoiseInjection.press_n`)."""
        self.press_ou = self.decay * self.press_ou + math.sqrt(1 - self.decay**2) * float(self.rng.standard_normal())
        f_norm = float(np.linalg.norm(force_b))
        pressing = f_norm > PRESSING_N
        self.press_gate += float(np.clip((1.0 if pressing and self.block_on else 0.0) - self.press_gate, -1 / 3, 1 / 3))
        extra_n = self.press_gate * self.noise.press_n * self.press_ou
        if not pressing or extra_n == 0.0:
            return np.zeros(6)
        return self.wbc.ee_force_to_torque(arm_target, force_b / f_norm * extra_n) / self.op.kp

    def _noise(self, t_s: float, free: bool) -> np.ndarray:
        """This frame's offset: the OU state times a gate that ramps over 3 frames (no step in the target)."""
        if t_s >= self.block_end_s:
            self.block_end_s = t_s + self.noise.block_s
            self.block_on = bool(self.rng.random() < self.noise.duty)
            if self.noise.close_p > 0:  # drawn only when asked for: close_p = 0 keeps the old sequence
                self.block_closes = self.block_on and bool(self.rng.random() < self.noise.close_p)
        self.ou = self.decay * self.ou + math.sqrt(1 - self.decay**2) * self.rng.standard_normal(N_ACTION)
        target = 1.0 if (free and self.block_on) else 0.0
        self.gate += float(np.clip(target - self.gate, -1 / 3, 1 / 3))
        return self.gate * self.sd * self.ou

    def tick(self, k: int, t_s: float, s: ProprioSample, obs: PolicyObservation | None) -> TickCommand:
        self._start(k, s)
        if k == 0:
            self.ou[:], self.gate, self.block_end_s = 0.0, 0.0, -1.0
            self.press_ou, self.press_gate = 0.0, 0.0
        if obs is None:
            return self._command(t_s, None, self.phase, self.force, "operator+noise")
        out = self.op.act(s.t_s, s, self.sim)
        clean = np.asarray(out.action, np.float32)
        self.phase, self.force = out.phase, np.asarray(out.force_intent_b, float)
        free = out.phase == "free"
        executed = clean.astype(np.float64) + self._noise(t_s, free)
        if free and self.block_closes:
            executed[GRIPPER_TARGET] = 0.0  # an early close; the label keeps the operator's own gripper
        if self.noise.press_n > 0:  # its random numbers are drawn only then (earlier folders reproduce)
            lo, hi = self.wbc.arm_q_limits
            extra = self._press_offset(executed[ARM_DIMS], self.force)
            executed[ARM_DIMS] = np.clip(executed[ARM_DIMS] + extra, lo, hi)
        run = self._command(t_s, executed, self.phase, self.force, "operator+noise")
        run.action = clean  # recorded: the clean label
        return run


class ReplayActor(_FrameActor):
    """A recorded episode's 15 Hz actions, executed exactly as the operator's were (`fwbc rollout
    --replay`); done at the recorded episode's last tick."""

    def __init__(self, actions: np.ndarray, wbc: WBC, n_ticks: int | None = None):
        super().__init__(wbc)
        a = np.asarray(actions, np.float32)
        if a.ndim != 2 or a.shape[1] != N_ACTION or not len(a):
            raise ValueError(f"replay needs (F, {N_ACTION}) actions, got {a.shape}")
        self.actions, self.n_ticks = a, n_ticks
        self.done = False

    def tick(self, k: int, t_s: float, s: ProprioSample, obs: PolicyObservation | None) -> TickCommand:
        self._start(k, s)
        action = self.actions[self.n] if obs is not None and self.n < len(self.actions) else None
        self.done = self.n_ticks is not None and k >= self.n_ticks - 1
        return self._command(t_s, action, "replay", np.zeros(3), "replay")


class ScenarioActor:
    """A scripted recording's 200 Hz command (estimator recordings: excitation, payloads, touches)."""

    needs_observation = False

    def __init__(self, operator, sim):
        self.op, self.sim = operator, sim

    @property
    def done(self) -> bool:
        return self.op.done

    def tick(self, k: int, t_s: float, s: ProprioSample, obs) -> TickCommand:
        cmd, phase, force = self.op.command(s.t_s, s, self.sim)
        return TickCommand(cmd, np.asarray(cmd.base_vel_cmd, float).copy(), phase, force, "scenario")


def operator_actor(operator, sim, wbc: WBC):
    """The actor that runs a task's operator: 15 Hz actions, or a recording's 200 Hz commands."""
    if getattr(operator, "rate", "frame") == "tick":
        return ScenarioActor(operator, sim)
    return OperatorActor(operator, sim, wbc)


class ScriptedActor:
    """A command per tick from a function of time (WBC checks and benchmarks); `push_at(t)`
    optionally sets a scripted external force at the hand (world frame, N) on the sim first."""

    needs_observation = False
    done = False

    def __init__(self, command_at: Callable[[float], WBCCommand], sim=None, push_at=None):
        self.command_at, self.sim, self.push_at = command_at, sim, push_at

    def tick(self, k: int, t_s: float, s: ProprioSample, obs) -> TickCommand:
        if self.push_at is not None:
            self.sim.set_ee_push(self.push_at(t_s))
        cmd = self.command_at(t_s)
        return TickCommand(cmd, np.asarray(cmd.base_vel_cmd, float).copy(), "scripted", np.zeros(3), "scripted")


# ---- chunk execution -------------------------------------------------------------------------
@dataclass
class Chunk:
    chunk_id: int
    actions: np.ndarray  # (H, 16)
    t_obs_s: float  # action i is meant for t_obs + i / fps
    t_ready_s: float  # when it reaches the robot (observation time + inference latency)


class ChunkExecutor:
    """Executes action chunks at 200 Hz.

    Action i of a chunk is meant for `t_obs + i/fps`, so the action at time t is the chunk evaluated
    at u = (t − t_obs)·fps, linearly interpolated between neighbouring actions (200/15 is not a whole
    number, so LeRobot's `ActionInterpolator` does not apply). A chunk takes over when it arrives
    (`t_ready`); actions whose time passed during inference are skipped (a slow policy acts late, as on
    a robot). Past the chunk's last action its arm and gripper targets are held — never extrapolated —
    and its base command ramps linearly to zero over `base_stop_s` (a stalled policy must not keep
    the base driving blind); before the first chunk the hold action (the pose at reset, base still).

    `ensemble_decay=m` turns on ACT's temporal ensembling: the policy is asked every frame
    (`n_action_steps` is 1) and the action at t is the average of every arrived chunk that still
    covers t, chunk j weighted exp(−m·j) with j = 0 the oldest (ACT's weights; m > 0 favours the
    older predictions, m = 0 is a plain mean). A chunk that no longer covers t drops out; with one
    chunk left this is plain execution.
    """

    def __init__(
        self,
        fps: float = POLICY_HZ,
        n_action_steps: int = 8,
        base_stop_s: float = 0.3,
        ensemble_decay: float | None = None,
    ):
        if ensemble_decay is not None and not math.isfinite(ensemble_decay):
            raise ValueError(f"ensemble_decay must be a finite number, got {ensemble_decay}")
        self.ensemble_decay = None if ensemble_decay is None else float(ensemble_decay)
        if self.ensemble_decay is not None:
            n_action_steps = 1  # temporal ensembling asks for a chunk every frame
        self.fps, self.n_action_steps, self.base_stop_s = float(fps), int(n_action_steps), float(base_stop_s)
        self.reset(np.zeros(N_ACTION))

    def reset(self, hold_action: np.ndarray) -> None:
        self.hold = np.asarray(hold_action, np.float64).copy()
        self.active: Chunk | None = None
        self.pending: list[Chunk] = []
        self.history: list[Chunk] = []  # every chunk pushed this episode (the episode log keeps them)
        self.ensemble: list[Chunk] = []  # arrived chunks still covering now (temporal ensembling)
        self._next_id = 0

    def push(self, actions: np.ndarray, t_obs_s: float, t_ready_s: float) -> Chunk:
        a = np.asarray(actions, np.float64)
        if a.ndim != 2 or a.shape[1] != len(self.hold) or len(a) == 0:
            raise ValueError(f"action chunk must be (H, {len(self.hold)}), got {a.shape}")
        c = Chunk(self._next_id, a, float(t_obs_s), float(t_ready_s))
        self._next_id += 1
        self.pending.append(c)
        self.history.append(c)
        return c

    def in_flight(self, t_s: float) -> bool:
        return any(c.t_ready_s > t_s for c in self.pending)

    def steps_used(self, t_s: float) -> float:
        """How many of the active chunk's actions are behind us (∞ with no chunk)."""
        return math.inf if self.active is None else (t_s - self.active.t_obs_s) * self.fps

    def needs_query(self, t_s: float, lead_steps: int = 0) -> bool:
        """No chunk in flight and the active one is `n_action_steps − lead` steps in (or absent).
        Half a step of slack: frames fall on 200 Hz ticks, so frame times are not exact multiples of 1/15 s."""
        return not self.in_flight(t_s) and self.steps_used(t_s) >= self.n_action_steps - lead_steps - 0.5

    def action_at(self, t_s: float) -> tuple[np.ndarray, str]:
        arrived = [c for c in self.pending if c.t_ready_s <= t_s + 1e-12]
        if arrived:
            self.active = arrived[-1]
            self.pending = [c for c in self.pending if c.t_ready_s > t_s + 1e-12]
            self.ensemble += arrived
        if self.active is None:
            return self.hold.copy(), "hold: no chunk yet"
        c = self.active
        u = max((t_s - c.t_obs_s) * self.fps, 0.0)
        last = len(c.actions) - 1
        if u >= last:  # hold the arm and gripper; bring the base to a stop rather than drive on blind
            a = c.actions[last].copy()
            held_s = (u - last) / self.fps
            a[BASE_DIMS] *= max(0.0, 1.0 - held_s / self.base_stop_s)
            return a, f"hold: chunk {c.chunk_id} used up"
        if self.ensemble_decay is None:
            self.ensemble = [c]
            return self._at(c, u), f"chunk {c.chunk_id} @ {u:.2f}"
        # ACT's temporal ensemble over the arrived chunks that still cover t (the newest, c, does)
        covering = [(e, (t_s - e.t_obs_s) * self.fps) for e in self.ensemble]
        covering = [(e, ue) for e, ue in covering if ue < len(e.actions) - 1]
        self.ensemble = [e for e, _ in covering]
        w = np.exp(-self.ensemble_decay * np.arange(len(covering)))
        a = sum(wj * self._at(e, max(ue, 0.0)) for wj, (e, ue) in zip(w, covering, strict=True)) / w.sum()
        return a, f"ensemble of {len(covering)}, newest chunk {c.chunk_id} @ {u:.2f}"

    @staticmethod
    def _at(c: Chunk, u: float) -> np.ndarray:
        """The chunk at fractional step u (0 ≤ u < H − 1), linear between neighbouring actions."""
        i = int(u)
        w = u - i
        return (1 - w) * c.actions[i] + w * c.actions[i + 1]


def action_to_command(a: np.ndarray, wbc: WBC, stroke_m: float) -> WBCCommand:
    """The 16-D action → the WBC: arm joint targets (clipped to the joint limits), gripper stroke
    (clipped to [0, stroke]), nominal base command (the WBC clips it to its limits). The E-pose part
    (dims 10–15) restates the arm targets and is not executed."""
    lo, hi = wbc.arm_q_limits
    return WBCCommand(
        base_vel_cmd=np.asarray(a[7:10], np.float64).copy(),
        arm_q_target=np.clip(a[0:6], lo, hi),
        gripper_q_target=float(np.clip(a[6], 0.0, stroke_m)),
    )


class PolicyActor:
    """A policy behind the action interface, queried at 15 Hz on the loop's frames.

    `infer(obs) -> (H, 16) chunk` is the policy; `local_policy(checkpoint)` builds it for a pi05_force
    checkpoint, the serving issue's client builds a remote one. Inference latency is modelled in sim
    time: `latency_s=None` uses the measured wall time of each query, a number fixes it. A new chunk
    is asked for `lead` frames before the active one reaches `n_action_steps`, lead = the last
    latency in frames (so with a slow policy the next chunk is on its way in time)."""

    needs_observation = True
    done = False

    def __init__(
        self,
        infer: Callable[[PolicyObservation], np.ndarray],
        spec: PolicySpec,
        wbc: WBC,
        stroke_m: float,
        latency_s: float | None = None,
        n_action_steps: int | None = None,
        temporal_ensemble: float | None = None,
        arm_speed_limit_rps: float | None = None,
        arm_from_pose: str = "never",
    ):
        self.infer, self.spec, self.wbc, self.stroke_m = infer, spec, wbc, stroke_m
        if arm_from_pose not in ARM_FROM_POSE_MODES:
            raise ValueError(f"arm_from_pose must be one of {', '.join(ARM_FROM_POSE_MODES)}, got {arm_from_pose!r}")
        self.arm_from_pose = arm_from_pose
        self.latency_s = latency_s
        if arm_speed_limit_rps is not None and not (math.isfinite(arm_speed_limit_rps) and arm_speed_limit_rps > 0):
            raise ValueError(f"arm_speed_limit_rps must be a positive number, got {arm_speed_limit_rps}")
        # the executed arm target moves at most this fast per joint (rad/s): a new chunk that starts
        # elsewhere than the last one ended is joined by a ramp, not a step the servo takes at full torque
        self.arm_step_rad = None if arm_speed_limit_rps is None else float(arm_speed_limit_rps) * CONTROL_DT_S
        self.exec = ChunkExecutor(spec.fps, n_action_steps or spec.n_action_steps, ensemble_decay=temporal_ensemble)
        self.queries: list[dict] = []
        self._last_valid = None
        self.last_event = ""

    def reset(self, hold_action: np.ndarray) -> None:
        self.exec.reset(hold_action)
        self.queries = []
        self.last_event = ""
        self._last_valid = np.asarray(hold_action, np.float64).copy()
        self._arm_sent = self._last_valid[ARM_DIMS].copy()
        if hasattr(self.infer, "reset"):
            self.infer.reset()

    def tick(self, k: int, t_s: float, s: ProprioSample, obs: PolicyObservation | None) -> TickCommand:
        last_lat = self.queries[-1]["latency_s"] if self.queries else 0.0
        lead = math.ceil(last_lat * self.exec.fps - 1e-9)
        self.last_event = ""
        if obs is not None and self.exec.needs_query(t_s, lead):
            t0 = time.perf_counter()
            try:
                if getattr(self.infer, "rtc", False):  # RTC freezes the actions executed while it thinks
                    chunk = np.asarray(self.infer(obs, inference_delay=lead), np.float64)
                else:
                    chunk = np.asarray(self.infer(obs), np.float64)
            except Exception as e:  # an unreachable server, a crashed policy: keep executing, ask again next frame
                chunk = None
                self.last_event = f"policy query failed: {type(e).__name__}: {e}"
            wall = time.perf_counter() - t0
            if chunk is not None and self._pose_drives(obs):
                chunk = self._arm_from_pose(chunk, obs.state[ARM_DIMS])
            if chunk is not None:
                lat = wall if self.latency_s is None else float(self.latency_s)
                stall_s = self.infer.extra_latency_s(t_s) if hasattr(self.infer, "extra_latency_s") else 0.0
                if stall_s > 0:
                    lat += stall_s
                    self.last_event = f"policy stalled {1e3 * stall_s:.0f} ms"
                try:
                    c = self.exec.push(chunk, obs.t_s, t_s + lat)
                except ValueError as e:  # a chunk of the wrong shape is not executed
                    self.last_event = f"policy chunk refused: {e}"
                else:
                    self.queries.append(
                        {
                            "chunk_id": c.chunk_id,
                            "t_obs_s": obs.t_s,
                            "t_ready_s": c.t_ready_s,
                            "latency_s": lat,
                            "wall_s": wall,
                        }
                    )
        a, source = self.exec.action_at(t_s)
        if not np.all(np.isfinite(a)):  # a broken chunk: keep executing the last good action
            a, source = self._last_valid.copy(), "hold: non-finite action"
        self._last_valid = a
        if self.arm_step_rad is not None:
            a = a.copy()
            a[ARM_DIMS] = self._arm_sent + np.clip(a[ARM_DIMS] - self._arm_sent, -self.arm_step_rad, self.arm_step_rad)
            self._arm_sent = a[ARM_DIMS].copy()
        cmd = action_to_command(a, self.wbc, self.stroke_m)
        return TickCommand(cmd, cmd.base_vel_cmd.copy(), "policy", np.zeros(3), source)

    def _pose_drives(self, obs: PolicyObservation) -> bool:
        if self.arm_from_pose == "until_held":
            return float(obs.memory.get("gripper_held", 0.0)) < 0.5
        return self.arm_from_pose == "always"

    def _arm_from_pose(self, chunk: np.ndarray, arm_q_meas: np.ndarray) -> np.ndarray:
        """The chunk with its arm joint targets replaced by the IK of its E poses, warm-started from
        the measured arm joints of the chunk's observation. A chunk of the wrong shape or with a
        non-finite pose is returned as it is (the executor refuses or holds it)."""
        if chunk.ndim != 2 or chunk.shape[1] != N_ACTION or not np.all(np.isfinite(chunk[:, EE_DIMS])):
            return chunk
        out, q = chunk.copy(), np.asarray(arm_q_meas, np.float64)
        for i, ee in enumerate(chunk[:, EE_DIMS]):
            quat = pin.Quaternion(pin.exp3(ee[3:]))
            q = self.wbc.solve_arm_ik(q, ee[:3], [quat.w, quat.x, quat.y, quat.z], ARM_FROM_POSE_IK_ITERATIONS)
            out[i, ARM_DIMS] = q
        return out


@dataclass(frozen=True)
class DaggerExec:
    """How the policy of a DAgger round executes (`fwbc collect --dagger` with `--n-action-steps`,
    `--noise-scale`, `--latency-ms`): the round should visit the states the policy visits when it is
    validated with the same settings. None: the checkpoint's own (latency: each query's wall time)."""

    n_action_steps: int | None = None
    noise_scale: float | None = None
    latency_ms: float | None = None

    def __post_init__(self):
        if self.n_action_steps is not None and self.n_action_steps < 1:
            raise ValueError(f"--n-action-steps must be ≥ 1, got {self.n_action_steps}")
        for name in ("noise_scale", "latency_ms"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ValueError(f"--{name.replace('_', '-')} must be a number ≥ 0, got {v}")

    @property
    def active(self) -> bool:
        return any(v is not None for v in (self.n_action_steps, self.noise_scale, self.latency_ms))


class DAggerActor:
    """DAgger's data collection: the policy drives, the scripted operator runs alongside on the
    same states (its state machine advancing on the world it sees) and labels every 15 Hz frame.
    The executed command is the policy's; the recorded action is the operator's label, so the
    episode is a demonstration of what the operator would do in the states the policy visits."""

    needs_observation = True

    def __init__(self, policy: PolicyActor, operator: OperatorActor):
        self.policy, self.operator = policy, operator

    @property
    def done(self) -> bool:
        return self.operator.done  # the operator gave up or finished: nothing left to label

    @property
    def queries(self) -> list[dict]:
        return self.policy.queries

    @property
    def exec(self) -> ChunkExecutor:  # the policy's chunks, logged with the episode
        return self.policy.exec

    def reset(self, hold: np.ndarray) -> None:
        self.policy.reset(hold)

    def tick(self, k: int, t_s: float, s: ProprioSample, obs: PolicyObservation | None) -> TickCommand:
        label = self.operator.tick(k, t_s, s, obs)
        run = self.policy.tick(k, t_s, s, obs)
        return TickCommand(
            run.cmd, run.base_cmd_nom, label.phase, label.force_intent_b, f"dagger {run.action_source}", label.action
        )


class HandoverActor:
    """A sub-skill evaluation: the scripted operator drives (its own actions, executed as in a
    demonstration) until the task has completed `stage` stages (`stage_of()`, set by the caller to
    the loop's stage count) and, with `state`, until the operator has entered that state of its own
    (e.g. wiping's `wipe`: its first stroke, pressing on the board; `fwbc.teleop`); from the next
    15 Hz frame on the policy drives from where the operator left the robot (its executor starts
    holding the operator's current command). The
    loop's observation history, force tokens and memory features run throughout, so at the handover
    the policy sees what it would have seen had it driven; what it is scored on is the stages after
    `stage`. Before the handover the robot is on the demonstrations' path, so the stages the policy
    could not reach on its own (e.g. the wiping press after a pick) are measured on every trial."""

    needs_observation = True
    done = False

    def __init__(self, operator: OperatorActor, policy: PolicyActor, stage: int | None, state: str | None = None):
        if stage is None and not state:
            raise ValueError("a handover needs a stage count, an operator state, or both")
        if stage is not None and not 0 <= int(stage) <= 4:
            raise ValueError(f"handover stage must be 0–4 (stages completed by the operator), got {stage}")
        if stage is not None and int(stage) == 0 and not state:
            raise ValueError("handover stage 0 needs an operator state (the policy would drive from the start)")
        if state and operator is not None and state not in operator.op.states:
            raise ValueError(f"handover state {state!r} is not one of the operator's: {', '.join(operator.op.states)}")
        self.operator, self.policy = operator, policy
        self.stage, self.state = (0 if stage is None else int(stage)), (state or None)
        self._seen_state = False  # the operator has entered `state` (it may leave it again at once)
        self.stage_of: Callable[[], int] = lambda: 0
        self.handover_s: float | None = None

    @property
    def queries(self) -> list[dict]:
        return self.policy.queries

    @property
    def exec(self) -> ChunkExecutor:
        return self.policy.exec

    def reset(self, hold: np.ndarray) -> None:
        self.policy.reset(hold)
        self.handover_s, self._seen_state = None, False

    def _ready(self) -> bool:
        if self.state is not None and not self._seen_state:
            self._seen_state = self.operator.op.state == self.state
        return self.stage_of() >= self.stage and (self.state is None or self._seen_state)

    def tick(self, k: int, t_s: float, s: ProprioSample, obs: PolicyObservation | None) -> TickCommand:
        if self.handover_s is None and k > 0 and obs is not None and self._ready():
            self.handover_s = t_s
            self.policy.reset(self.operator.frames.current(t_s))
        if self.handover_s is None:
            return self.operator.tick(k, t_s, s, obs)
        return self.policy.tick(k, t_s, s, obs)


class ExternalActor:
    """Actions handed in from outside (the Gymnasium env), executed like the operator's
    (`FrameActions`: one action per 15 Hz frame, reached by the end of the frame)."""

    needs_observation = False
    done = False

    def __init__(self, wbc: WBC, stroke_m: float):
        self.wbc, self.stroke_m = wbc, stroke_m
        self.reset(np.zeros(N_ACTION))

    def reset(self, hold_action: np.ndarray) -> None:
        self.frames = FrameActions(hold_action)

    def set_action(self, a: np.ndarray, t_s: float) -> None:
        self.frames.set_action(a, t_s)

    def current(self, t_s: float) -> np.ndarray:
        return self.frames.current(t_s)

    def tick(self, k, t_s, s, obs) -> TickCommand:
        cmd = action_to_command(self.current(t_s), self.wbc, self.stroke_m)
        return TickCommand(cmd, cmd.base_vel_cmd.copy(), "env", np.zeros(3), "env")


class LocalPolicy:
    """`infer(obs) -> (H, 16)` for a pi05_force checkpoint: the dataset's keys → LeRobot's
    preprocessor → `predict_action_chunk` → postprocessor (unnormalise). The flow-matching noise of
    query n is drawn from seed `seed · 100003 + n` (or the `noise_seed` a caller passes, as the
    policy server does), so a rollout is reproducible, locally and over the network.

    `rtc=True` turns on Real-Time Chunking with LeRobot's own implementation (`RTCConfig` and the
    policy's RTC processor, which guides the new chunk towards the previous chunk's remaining actions
    over the first `inference_delay` steps). The leftover is taken by time (the previous chunk from
    this observation's time on, in the model's normalised space) rather than with LeRobot's
    `ActionQueue`, whose index-per-15-Hz-step consumption does not fit a time-indexed executor that
    interpolates to 200 Hz; latency is tracked by the actor (in sim time) rather than `LatencyTracker`."""

    def __init__(
        self,
        checkpoint,
        image_px: int | None = None,
        seed: int = 0,
        rtc: bool = False,
        noise_scale: float | None = None,
    ):

        from fwbc.policy.train import checkpoint_step, load_policy

        self.policy, self.pre, self.post = load_policy(checkpoint)
        self.checkpoint_step = checkpoint_step(checkpoint)  # recorded with each rollout (provenance)
        self.policy.eval()
        self.spec = PolicySpec.from_config(self.policy.config)
        check_compatible(self.spec, image_px)
        self.seed, self.n_queries = seed, 0
        if noise_scale is not None and not 0.0 <= noise_scale <= 1.0:
            raise ValueError(f"noise_scale must be in [0, 1], got {noise_scale}")
        self.noise_scale = noise_scale  # None: the checkpoint's inference_noise_scale
        self.rtc = bool(rtc)
        if self.rtc:
            from lerobot.policies.rtc.configuration_rtc import RTCConfig

            if not self.policy.supports_rtc():
                raise ValueError(f"{checkpoint}: this policy does not support real-time chunking")
            if self.policy.config.use_relative_actions:  # its leftover chunk is relative to an older state
                raise ValueError(f"{checkpoint}: real-time chunking with relative actions is not supported")
            self.policy.config.rtc_config = RTCConfig(execution_horizon=self.spec.n_action_steps)
            self.policy.init_rtc_processor()
        self._raw = None  # the last chunk in the model's space, for RTC
        self._raw_t_obs = 0.0

    def reset(self) -> None:
        self.policy.reset()
        self.n_queries = 0
        self._raw = None

    def __call__(self, obs: PolicyObservation, inference_delay: int = 0, noise_seed: int | None = None) -> np.ndarray:
        import torch

        cfg = self.policy.config
        batch = self.pre(policy_batch(obs, self.spec.cameras, self.spec.force_source))
        if noise_seed is None:
            noise_seed = self.seed * 100_003 + self.n_queries
        self.n_queries += 1
        gen = torch.Generator().manual_seed(int(noise_seed))
        noise = torch.randn(1, cfg.chunk_size, cfg.max_action_dim, generator=gen)
        noise = noise * (cfg.inference_noise_scale if self.noise_scale is None else self.noise_scale)
        kwargs = {}
        if self.rtc and self._raw is not None:
            start = int(round((obs.t_s - self._raw_t_obs) * self.spec.fps))
            left = self._raw[:, start:]
            if left.shape[1] > 0:
                kwargs = {"inference_delay": int(inference_delay), "prev_chunk_left_over": left}
        with torch.no_grad():
            raw = self.policy.predict_action_chunk(batch, noise=noise, **kwargs)[..., : self.spec.action_dim]
        self._raw, self._raw_t_obs = raw, obs.t_s
        return self.post(raw)[0].float().cpu().numpy()


ENSEMBLE_SEP = "&"  # `RUN_A&RUN_B`: one policy that averages the chunks of several checkpoints


class CheckpointEnsemble:
    """Several checkpoints of one recipe (e.g. training seeds) as one policy: every query asks each
    member for its chunk and executes the per-step mean of the arm and base targets, and the median
    of the gripper target (with 3 or more members a majority, so one member's early close is not
    executed half-way). The members must agree on everything the loop reads (`PolicySpec`); each
    keeps its own normaliser, and all draw the noise a single policy would (the same seeds). Query
    cost is the members' sum (run one after another). Measured on the door: no gain (docs/policy.md)."""

    rtc = False

    def __init__(self, members: list):
        if len(members) < 2:
            raise ValueError("an ensemble needs at least two checkpoints")
        specs = {m.spec for m in members}
        if len(specs) > 1:
            raise PolicySpecError(f"ensemble members disagree on what they read or return: {sorted(map(str, specs))}")
        self.members, self.spec = members, members[0].spec
        self.checkpoint_step = [getattr(m, "checkpoint_step", None) for m in members]

    def reset(self) -> None:
        for m in self.members:
            m.reset()

    def __call__(self, obs: PolicyObservation, noise_seed: int | None = None) -> np.ndarray:
        kw = {} if noise_seed is None else {"noise_seed": noise_seed}  # the policy server's seed, to every member
        chunks = np.stack([np.asarray(m(obs, **kw), np.float64) for m in self.members])  # (M, H, 16)
        out = chunks.mean(axis=0)
        out[:, GRIPPER_DIM] = np.median(chunks[:, :, GRIPPER_DIM], axis=0)
        return out
