"""Streaming cost of the estimators on one core: HSR-Force `step` (median, p99) beside GMO-SI in the
same run, on a recorded touch episode. Target (issue 5): HSR-Force median ≤ 200 µs (4 % of 5 ms).
Training time for one HSR-Force seed is printed by `fwbc estimator train` (see docs/estimation.md).
Run: python benchmarks/estimator_speed.py [--json docs/estimator/estimator_speed.json]"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from fwbc.data.checkpoint import SHIPPED, shipped
from fwbc.data.stream import read_stream
from fwbc.estimation.features import free_motion_mask
from fwbc.estimation.gmo_si import GMOSI, identify
from fwbc.estimation.hsr_force import HSRForce
from fwbc.estimation.replay import samples_from_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.record import record


def time_steps(est, samples) -> list[float]:
    est.reset()
    out = []
    for s in samples:
        t0 = time.perf_counter()
        est.step(s)
        out.append((time.perf_counter() - t0) * 1e6)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(shipped("hsr_force")))
    add_json_arg(ap, "docs/estimator/estimator_speed.json")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        st = read_stream(record("touch", 10.0, 0, tmp, progress=False).stream_path)
        ex = read_stream(record("excite", 10.0, 1, Path(tmp) / "ex", progress=False).stream_path)
    samples = list(samples_from_stream(st))
    hsr = HSRForce.load(a.checkpoint)
    gmo = GMOSI.load(shipped("gmo_si")) if SHIPPED["gmo_si"].exists() else GMOSI(identify([ex], [free_motion_mask(ex)]))
    print(f"per 200 Hz step, µs, {len(samples)} steps, one core:   median     p99")
    figs = {"steps": len(samples)}
    for name, est in (("HSR-Force", hsr), ("GMO-SI", gmo)):
        t = time_steps(est, samples)
        print(f"  {name:<10}                                 {statistics.median(t):7.1f} {np.percentile(t, 99):7.1f}")
        figs[f"{name}_step_us"] = {"median": statistics.median(t), "p99": np.percentile(t, 99)}
    print("  target: HSR-Force median <= 200 µs")
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
