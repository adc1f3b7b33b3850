"""Two reference figures of docs/estimation.md, from fresh recordings of the `default` sim:

1. What the physics prior in the state expert already explains: per-joint MAE of τ_meas on one
   excitation recording against zero, RNEA(q, q̇, 0) (gravity + Coriolis under the apparent gravity
   −acc) and RNEA(q, q̇, q̈̂) (+ the inertial term with the estimator's own filtered q̈̂) — the
   nominal arm of the robot description, as `fwbc.estimation.features.nominal_torque` computes it.
2. The offset floor of the known-load Episode MAE: with the free dynamics known exactly (the true
   external torque `gt_tau_ext`) and only the per-episode current-sensor offsets unknown (N(0, s.d.)
   per joint, `MotorEffects.arm_tau_offset_sd_nm`), the static / dynamic Episode MAE over the
   calibration recordings, each with `--draws` offset draws; and the same without offsets (what the
   DLS projection and the load definition alone leave).

    python benchmarks/estimator_floors.py [--root fwbc_out/floors] [--calib 10] [--draws 10] \
        [--json docs/estimator/floors.json]

Recordings use the estimator protocol's training seeds (excitation 11, calibration 13,
benchmarks/estimator_profiles.py), so the figures describe training-split episodes; `--resume`
recording, so a rerun reuses them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fwbc.data.collect import list_episodes
from fwbc.data.stream import read_stream
from fwbc.estimation.features import accel_estimate, nominal_torque
from fwbc.estimation.metrics import ForceAdapter, episode_metrics
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.collect import collect
from fwbc.sim.config import SimConfig

EXCITE_SEED, CALIB_SEED = 11, 13


def record(task: str, n: int, seed: int, out: Path) -> list[Path]:
    """n recordings without cameras (kept: a rerun reuses them), their stream paths."""
    collect(out, task=task, episodes=n, seed=seed, cameras=False, export=False, resume=True)
    return [p for p, _ in list_episodes(out)][:n]


def prior_mae(st: dict) -> dict:
    q, dq, tau = st["arm_q"], st["arm_dq"], st["arm_tau_meas"]
    acc = st["imu_acc"]
    zero = np.zeros_like(dq)
    terms = {
        "zero": zero,
        "gravity_coriolis": nominal_torque(q, dq, zero, acc),
        "rnea_with_accel": nominal_torque(q, dq, accel_estimate(dq), acc),
    }
    return {k: np.abs(tau - v).mean(axis=0).round(3).tolist() for k, v in terms.items()}


def offset_floor(paths: list[Path], draws: int, sd: float, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    adapter = ForceAdapter()
    with_off, without = {"static": [], "dynamic": []}, {"static": [], "dynamic": []}
    for p in paths:
        st = read_stream(p)
        tau = st["gt_tau_ext"]
        m = episode_metrics("calib", st, tau, adapter.force_n(st["arm_q"], tau))
        for k in without:
            without[k].append(m[f"episode_err_{k}"])
        for _ in range(draws):
            t = tau + rng.normal(0.0, sd, size=6)
            m = episode_metrics("calib", st, t, adapter.force_n(st["arm_q"], t))
            for k in with_off:
                with_off[k].append(m[f"episode_err_{k}"])
    return {
        "episodes": len(paths),
        "draws_per_episode": draws,
        "offset_sd_nm": sd,
        "episode_mae_with_offsets_n": {k: round(float(np.nanmean(v)), 3) for k, v in with_off.items()},
        "episode_mae_without_offsets_n": {k: round(float(np.nanmean(v)), 3) for k, v in without.items()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default="fwbc_out/floors")
    ap.add_argument("--calib", type=int, default=10, help="calibration recordings (training seed 13)")
    ap.add_argument("--draws", type=int, default=10, help="offset draws per calibration recording")
    add_json_arg(ap, "docs/estimator/floors.json")
    a = ap.parse_args()
    root = Path(a.root)
    excite = record("excite", 1, EXCITE_SEED, root / "excite")
    calib = record("calib", a.calib, CALIB_SEED, root / "calib")
    res = {
        "prior_per_joint_mae_nm": {
            "recording": f"excite seed {EXCITE_SEED} episode 0",
            **prior_mae(read_stream(excite[0])),
        },
        "offset_floor": offset_floor(calib, a.draws, SimConfig().motor.arm_tau_offset_sd_nm),
    }
    print(json.dumps(res, indent=2))
    write_figures(a.json, res)


if __name__ == "__main__":
    main()
