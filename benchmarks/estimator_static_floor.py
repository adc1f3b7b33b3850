"""The state-only floor of the static known-load Episode MAE (docs/estimation.md, "Round 2").

Every calibration recording holds the payload at the same posture from its first tick, so a predictor
of the free torque from the state alone can at best return one value there. The best such constant is
taken as the mean true (noise-free, `oracle_tau_free_meas`) free torque at the hold over FIT episodes;
its per-episode Episode MAE on EVAL episodes is what the per-episode offsets and masses leave.

python benchmarks/estimator_static_floor.py --fit ROOT/est/calib --n-fit 40 --eval ROOT/test/calib \
    [--json docs/estimator/default/round2/static_floor.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fwbc.data.stream import read_stream
from fwbc.estimation.metrics import CALIB_STATIC_RPS, ForceAdapter
from fwbc.eval.report import add_json_arg, write_figures


def holds(folder: str) -> list[tuple[dict, np.ndarray]]:
    paths = sorted(Path(folder).rglob("*.parquet"))
    if not paths:
        raise SystemExit(f"{folder}: no calibration streams (`fwbc collect --task calib`)")
    out = []
    for p in paths:
        st = read_stream(p)
        out.append((st, (st["payload_kg"] > 0) & (np.linalg.norm(st["arm_dq"], axis=1) < CALIB_STATIC_RPS)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fit", required=True, help="calibration recordings the constant is taken from")
    ap.add_argument("--n-fit", type=int, default=None, help="only the first N of them (the training split)")
    ap.add_argument("--eval", required=True, nargs="+", help="calibration recordings to score")
    ap.add_argument("--eval-from", type=int, default=0, help="skip the first N episodes of each --eval folder")
    add_json_arg(ap, "docs/estimator/default/round2/static_floor.json")
    a = ap.parse_args()
    fit = holds(a.fit)[: a.n_fit]
    per_ep = np.array([st["oracle_tau_free_meas"][s].mean(0) for st, s in fit])
    const_nm = per_ep.mean(0)
    adapter, rng, res = ForceAdapter(), np.random.default_rng(0), {}
    res["free_torque_at_hold_sd_nm"] = per_ep.std(0)
    res["fit_episodes"] = len(fit)
    for folder in a.eval:
        err = []
        for st, s in holds(folder)[a.eval_from :]:
            f_gt = np.linalg.norm(st["gt_wrench_ee"][s, :3], axis=1).mean()
            err.append(adapter.force_n(st["arm_q"][s], const_nm[None] - st["arm_tau_meas"][s]).mean() - f_gt)
        e = np.abs(err)
        boot = [rng.choice(e, len(e)).mean() for _ in range(200)]
        res[folder] = {"episodes": len(e), "episode_mae_static_n": e.mean(), "ci95": np.percentile(boot, [2.5, 97.5])}
        lo, hi = res[folder]["ci95"]
        print(f"{folder}: {len(e)} episodes, state-only floor Episode MAE {e.mean():.2f} N [{lo:.2f}, {hi:.2f}]")
    sd = np.round(res["free_torque_at_hold_sd_nm"], 2)
    print("s.d. of the free torque at the hold over the fit episodes (N·m):", sd)
    write_figures(a.json, res)


if __name__ == "__main__":
    main()
