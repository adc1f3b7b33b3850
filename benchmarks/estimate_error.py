"""HSR-Force's error in the closed-loop tasks: the shipped estimator over the scripted operator's door
and wiping episodes (validation seeds, no cameras), τ̂_ext − τ_ext per arm joint: s.d. (N·m) and the
lag-one autocorrelation at 200 Hz. These are the error model of the estimate-quality sweep
(`fwbc.estimation.degraded`, docs/benchmark.md): its noise at K × this s.d., with this correlation.
python benchmarks/estimate_error.py [--episodes 6] [--root fwbc_out/estimate_error] [--json OUT.json]"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from fwbc.cli import main as fwbc  # noqa: E402
from fwbc.data.checkpoint import shipped  # noqa: E402
from fwbc.data.collect import list_episodes  # noqa: E402
from fwbc.data.stream import read_stream  # noqa: E402
from fwbc.estimation.hsr_force import HSRForce  # noqa: E402
from fwbc.eval.report import add_json_arg, write_figures  # noqa: E402

SEED = 32100  # validation seeds (31000–33999): never test seeds


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6, help="per task")
    ap.add_argument("--root", default="fwbc_out/estimate_error")
    add_json_arg(ap, "docs/benchmark/estimate_error.json")
    a = ap.parse_args()
    est = HSRForce.load(shipped("hsr_force"))
    out = {}
    for task in ("door", "wipe"):
        d = Path(a.root) / task
        args = ["collect", "--task", task, "--episodes", str(a.episodes), "--seed", str(SEED), "--out", str(d)]
        if fwbc([*args, "--no-cameras", "--no-lerobot", "--resume"]) != 0:
            raise SystemExit(f"collect {task} failed")
        errs, lag = [], []
        for path, _ in list_episodes(d):
            st = read_stream(path)
            e = est.run(st)["tau_ext_hat"] - st["gt_tau_ext"]
            e = e[np.all(np.isfinite(e), axis=1)]
            errs.append(e)
            lag.append((e[1:], e[:-1]))
        e = np.concatenate(errs)
        sd = e.std(axis=0)
        a1 = np.concatenate([x for x, _ in lag]) - e.mean(0)
        a0 = np.concatenate([y for _, y in lag]) - e.mean(0)
        rho = (a1 * a0).mean(0) / (a1.std(0) * a0.std(0))
        out[task] = {
            "episodes": len(errs),
            "ticks": len(e),
            "error_sd_nm": np.round(sd, 4).tolist(),
            "error_mean_nm": np.round(e.mean(0), 4).tolist(),
            "lag1_autocorrelation": np.round(rho, 4).tolist(),
            "correlation_time_s": np.round(-0.005 / np.log(np.clip(rho, 1e-6, 0.999999)), 4).tolist(),
        }
        print(task, json.dumps(out[task]))
    e_sd = np.mean([out[t]["error_sd_nm"] for t in out], axis=0)
    e_rho = np.mean([out[t]["lag1_autocorrelation"] for t in out], axis=0)
    out["both"] = {"error_sd_nm": np.round(e_sd, 4).tolist(), "lag1_autocorrelation": np.round(e_rho, 4).tolist()}
    print("both", json.dumps(out["both"]))
    write_figures(a.json, out)


if __name__ == "__main__":
    main()
