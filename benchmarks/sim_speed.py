"""Real-time factor of `fwbc sim record` (WBC + ground truth + logging at 200 Hz), with and without
cameras, beside bare `mj_step` on the same model in the same process. One core.

Targets (issue 2): record ≥ 8× real time without cameras; ≥ 0.6 of bare mj_step speed.
Run: python benchmarks/sim_speed.py [--json docs/sim/sim_speed.json]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from fwbc.eval.report import add_json_arg, write_figures  # noqa: E402
from fwbc.runtime.record import record  # noqa: E402
from fwbc.sim.robot_sim import SimRobot  # noqa: E402


def bare_steps_per_s(seconds: float) -> float:
    sim = SimRobot()
    sim.reset(seed=0)
    sim.write(sim.hold_command())
    n = int(seconds * 1000)
    t0 = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, nstep=n)
    return n / (time.perf_counter() - t0)


def record_rtf(scenario: str, seconds: float, cameras: bool) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        record(scenario, seconds, 0, tmp, cameras=cameras, progress=False)
        return seconds / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="drive")
    add_json_arg(ap, "docs/sim/sim_speed.json")
    a = ap.parse_args()
    bare, rec = [], []
    for _ in range(a.repeats):  # interleaved, so drifts in machine speed hit both alike
        bare.append(bare_steps_per_s(a.seconds) / 1000.0)
        rec.append(record_rtf(a.scenario, a.seconds, cameras=False))
    rtf_cam = record_rtf(a.scenario, min(a.seconds, 3.0), cameras=True)
    b, r = statistics.median(bare), statistics.median(rec)
    print(f"bare mj_step (same model):     {b:5.1f}x real time  ({b * 1000:.0f} steps/s), median of {a.repeats}")
    print(
        f"record, {a.scenario}, no cameras:   {r:5.1f}x real time  ratio to bare {r / b:.2f}   (targets: >= 8x, >= 0.6)"
    )
    print(f"record, 3 cameras 96px @15 Hz: {rtf_cam:5.1f}x real time  ratio to bare {rtf_cam / b:.2f}")
    figs = {
        "bare_mj_step_x_real_time": bare,
        "record_no_cameras_x_real_time": rec,
        "record_3_cameras_x_real_time": rtf_cam,
    }
    figs |= {"median_bare_x": b, "median_record_x": r, "ratio_record_to_bare": r / b, "scenario": a.scenario}
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
