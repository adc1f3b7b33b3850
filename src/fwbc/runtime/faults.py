"""Seeded fault injection for closed-loop episodes (`fwbc rollout --fault NAME[,NAME…]`).

Each fault acts in one window of the episode, drawn from the episode's seed (start uniform in
[2 s, 2 s + 40 % of the episode], 1.5 s long; a spike lasts one tick):
  torque_dropout   NaN on one arm joint's measured torque
  torque_spike     one arm joint's measured torque × 10 for one tick
  imu_freeze       the IMU (orientation, gyro, accelerometer) repeats its last reading
  encoder_stuck    one arm joint's angle stays at its last reading
  estimator_crash  the estimator raises
  policy_stall_MS  every policy query in the window takes MS ms longer (50, 200, 1000)
  reorder          samples arrive out of order (swapped pairs) and duplicated
  server_drop      the policy is unreachable (queries raise), then comes back
What the loop does about each is documented in docs/runtime.md ("Faults"); every injected fault and
every reaction is in the episode log's `event` column.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from fwbc.robot.interface import CONTROL_DT_S

SENSOR_FAULTS = ("torque_dropout", "torque_spike", "imu_freeze", "encoder_stuck", "reorder")
FAULTS = (*SENSOR_FAULTS, "estimator_crash", "policy_stall_50", "policy_stall_200", "policy_stall_1000", "server_drop")
WINDOW_S = 1.5


@dataclass(frozen=True)
class Fault:
    name: str
    t_start_s: float
    t_end_s: float
    joint: int = 0

    def active(self, t_s: float) -> bool:
        return self.t_start_s <= t_s < self.t_end_s


def plan_faults(names: str | list[str], seed: int, episode_s: float) -> list[Fault]:
    """Faults by name, each in a window drawn from `seed` (the same seed gives the same schedule)."""
    items = [n for n in (names.split(",") if isinstance(names, str) else names) if n]
    rng = np.random.default_rng(seed + 31_337)
    out = []
    for n in items:
        if n not in FAULTS:
            raise ValueError(f"unknown fault {n!r}; choose from {', '.join(FAULTS)}")
        t0 = float(rng.uniform(2.0, 2.0 + 0.4 * max(episode_s - 2.0, 0.0)))
        dur = CONTROL_DT_S if n == "torque_spike" else WINDOW_S
        out.append(Fault(n, t0, t0 + dur, int(rng.integers(0, 6))))
    return out


class FaultyRobot:
    """A `Robot` whose samples go through the sensor faults (the robot itself is untouched)."""

    def __init__(self, robot, faults: list[Fault]):
        self.robot, self.faults = robot, [f for f in faults if f.name in SENSOR_FAULTS]
        self.control_hz = robot.control_hz
        self.last_event = ""
        self._prev = None  # the last sample handed out
        self._held = None  # a sample kept back by `reorder`

    def reset(self, *a, **kw):
        self._prev = self._held = None
        return self.robot.reset(*a, **kw)

    def write(self, cmd) -> None:
        self.robot.write(cmd)

    def first(self, s):
        self._prev = s
        return s

    def step(self):
        s = self.robot.step()
        t = s.t_s
        events = []
        out = copy.copy(s)
        for f in self.faults:
            if not f.active(t) or self._prev is None:
                continue
            if f.name == "torque_dropout":
                out.arm_tau_meas = out.arm_tau_meas.copy()
                out.arm_tau_meas[f.joint] = np.nan
            elif f.name == "torque_spike":
                out.arm_tau_meas = out.arm_tau_meas.copy()
                out.arm_tau_meas[f.joint] *= 10.0
            elif f.name == "imu_freeze":
                out.imu_quat_wxyz, out.imu_gyro, out.imu_acc = (
                    self._prev.imu_quat_wxyz,
                    self._prev.imu_gyro,
                    self._prev.imu_acc,
                )
            elif f.name == "encoder_stuck":
                out.arm_q = out.arm_q.copy()
                out.arm_q[f.joint] = self._prev.arm_q[f.joint]
            elif f.name == "reorder":  # per 4 ticks: normal, duplicate (hold this one back), newer, the held older one
                phase = int(round(t * self.control_hz)) % 4
                if phase == 1:
                    self._held, out = out, self._prev
                elif phase == 3 and self._held is not None:
                    out, self._held = self._held, None
            events.append(f"fault {f.name}")
        self.last_event = "; ".join(events)
        self._prev = out
        return out

    def __getattr__(self, name):  # anything else (sim-only helpers) from the wrapped robot
        return getattr(self.robot, name)


class FaultyEstimator:
    """The estimator raises inside `estimator_crash` windows (by the sample's time)."""

    def __init__(self, est, faults: list[Fault]):
        self.est, self.faults = est, [f for f in faults if f.name == "estimator_crash"]

    def reset(self) -> None:
        self.est.reset()

    def step(self, s):
        if any(f.active(s.t_s) for f in self.faults):
            raise RuntimeError("fault estimator_crash (injected)")
        return self.est.step(s)


class FaultyPolicy:
    """A policy whose queries stall (`policy_stall_MS`: extra latency in sim time) or fail
    (`server_drop`: the query raises ConnectionError) inside their windows."""

    def __init__(self, infer, faults: list[Fault]):
        self.infer, self.spec = infer, infer.spec
        self.faults = [f for f in faults if f.name.startswith("policy_stall_") or f.name == "server_drop"]
        self.rtc = getattr(infer, "rtc", False)

    def reset(self) -> None:
        if hasattr(self.infer, "reset"):
            self.infer.reset()

    def extra_latency_s(self, t_s: float) -> float:
        return sum(
            int(f.name.rsplit("_", 1)[1]) / 1e3 for f in self.faults if f.name != "server_drop" and f.active(t_s)
        )

    def __call__(self, obs, **kw):
        if any(f.name == "server_drop" and f.active(obs.t_s) for f in self.faults):
            raise ConnectionError("fault server_drop (injected): policy server unreachable")
        return self.infer(obs, **kw)
