"""The largest per-tick change of the base command in recorded episodes, against the WBC's base
acceleration limit (`WBCConfig.base_accel_limit` × 5 ms): a limit above every demonstration's steps
leaves the demonstrations unchanged. Reads the 200 Hz streams of `fwbc collect` folders:
python benchmarks/base_command_steps.py DIR [DIR ...] [--json docs/runtime/base_command_steps.json]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.control.wbc import WBCConfig
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.robot.interface import CONTROL_DT_S


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dirs", nargs="+")
    add_json_arg(ap, "docs/runtime/base_command_steps.json")
    a = ap.parse_args()
    paths = sorted(p for d in a.dirs for p in Path(d).rglob("stream/ep_*.parquet"))
    if not paths:
        raise SystemExit(f"no streams under {a.dirs}")
    worst = {"base_cmd_nom": np.zeros(3), "base_cmd_exec": np.zeros(3)}
    for p in tqdm(paths, desc="streams", unit="episode"):
        st = read_stream(p)
        for k in worst:
            worst[k] = np.maximum(worst[k], np.abs(np.diff(np.asarray(st[k]), axis=0)).max(0))
    limit = np.asarray(WBCConfig().base_accel_limit) * CONTROL_DT_S
    print(f"{len(paths)} episodes; per-tick change (vx m/s, vy m/s, ωz rad/s)")
    for k, v in worst.items():
        print(f"  max |Δ {k}|: {np.round(v, 4).tolist()}  = {np.round(v / CONTROL_DT_S, 2).tolist()} per s")
    ratio = np.round(worst["base_cmd_exec"] / limit, 2).tolist()
    print(f"  WBC limit:          {np.round(limit, 4).tolist()}  ratio of the worst step: {ratio}")
    figs = {"episodes": len(paths), "wbc_limit_per_tick": limit, "worst_exec_step_over_limit": ratio}
    write_figures(a.json, figs | {f"max_step_per_tick_{k}": v for k, v in worst.items()})


if __name__ == "__main__":
    main()
