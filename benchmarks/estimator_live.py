"""The estimator live in the loop vs the τ_cmd convention it was trained on: the scripted operator's
door episode with HSR-Force running every tick, its force error at the hand in free motion and in
contact; then the same recorded stream re-estimated with `arm_tau_cmd` shifted back one tick (the
pre-runtime convention: this tick's command instead of the one in force when the sample was taken).
Run: python benchmarks/estimator_live.py [--json docs/runtime/estimator_live.json]"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from fwbc.data.checkpoint import shipped
from fwbc.data.stream import read_stream
from fwbc.estimation.hsr_force import HSRForce
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.demo import estimated_force_n
from fwbc.runtime.episode import run_episode


def errors(st: dict, tau: np.ndarray) -> tuple[float, float]:
    f_est = estimated_force_n({**st, "tau_ext_hat": tau})
    err = np.abs(f_est - np.linalg.norm(st["gt_wrench_ee"][:, :3], axis=1))
    free = ~st["gt_contact"]
    return float(np.nanmean(err[free])), float(np.nanmean(err[~free]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(shipped("hsr_force")))
    ap.add_argument("--seed", type=int, default=9001)
    add_json_arg(ap, "docs/runtime/estimator_live.json")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        r = run_episode("door", 0, a.seed, Path(tmp), cameras=False, estimator=HSRForce.load(a.checkpoint))
        st = read_stream(Path(tmp) / r.stream)
    live = errors(st, st["tau_ext_hat"])
    old = {**st, "arm_tau_cmd": np.concatenate([st["arm_tau_cmd"][1:], st["arm_tau_cmd"][-1:]])}
    shifted = errors(st, HSRForce.load(a.checkpoint).run(old)["tau_ext_hat"])
    print(f"door seed {a.seed}, operator stage {r.stage}/5; |f| error free / contact (N):")
    print(f"  live (sample's τ_cmd):          {live[0]:.2f} / {live[1]:.2f}")
    print(f"  old convention (this tick's):   {shifted[0]:.2f} / {shifted[1]:.2f}")
    figs = {"seed": a.seed, "operator_stage": r.stage, "live_force_error_free_contact_n": live}
    write_figures(a.json, figs | {"old_convention_force_error_free_contact_n": shifted})


if __name__ == "__main__":
    main()
