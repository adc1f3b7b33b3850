"""How chunks join, in closed loop: plain switches, LeRobot's RTC guidance and ACT's temporal
ensembling, same policy, seed and fixed latency. Per mode: the jump of the arm targets at chunk
switches (rad, summed over the six joints; plain and RTC), the executed arm targets' frame-to-frame
step (all modes; `executed_frame_steps_rad`), and the query count and cost (RTC backpropagates
through the denoiser; ensembling asks every frame).
Run: python benchmarks/rtc_jump.py [--seconds 4] [--json docs/runtime/rtc_jump.json]"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from fwbc.eval.report import add_json_arg, write_figures  # noqa: E402
from fwbc.runtime.episode import rollout  # noqa: E402
from fwbc.runtime.log import chunk_switch_jumps_rad, executed_frame_steps_rad  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default="tiny_gt")
    ap.add_argument("--task", default="door")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--latency-ms", type=float, default=200.0)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--noise-scale", type=float, default=None, help="flow-matching noise (default: the checkpoint's)")
    ap.add_argument("--compensation", default="gt", choices=["off", "on", "gt"])
    ap.add_argument("--ensemble-decay", type=float, default=0.01, help="temporal ensembling's m (ACT: 0.01)")
    add_json_arg(ap, "docs/runtime/rtc_jump.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    figs = {"policy": a.policy, "task": a.task, "seed": a.seed, "latency_ms": a.latency_ms, "seconds": a.seconds}
    figs |= {"noise_scale": a.noise_scale, "compensation": a.compensation}
    with tempfile.TemporaryDirectory() as tmp:
        modes = (("plain", {}), ("rtc", {"rtc": True}), ("ensemble", {"temporal_ensemble": a.ensemble_decay}))
        for name, how in modes:
            r = rollout(
                a.policy,
                a.task,
                a.seed,
                Path(tmp) / name,
                compensation=a.compensation,
                latency_ms=a.latency_ms,
                max_seconds=a.seconds,
                noise_scale=a.noise_scale,
                **how,
            )
            st = executed_frame_steps_rad(r["frames"])
            f = {"queries": r["query"]["n"], "query_wall_ms_median": r["query"]["wall_ms_median"]}
            f |= {f"executed_step_rad_{q}": float(np.percentile(st, k)) for q, k in (("median", 50), ("p95", 95))}
            f["executed_step_rad_max"] = float(st.max())
            line = f"{name:<8} {f['queries']} queries ({f['query_wall_ms_median']} ms median)"
            if name != "ensemble":  # every frame's chunk takes over under ensembling: no switch to measure
                j = chunk_switch_jumps_rad(r["frames"])
                f |= {"switches": len(j), "jump_rad_mean": j.mean(), "jump_rad_max": j.max()}
                line += f"; switch jump {j.mean():.3f} rad mean, {j.max():.3f} max"
            figs[name] = f
            print(
                line + f"; executed step {f['executed_step_rad_median']:.3f} median, "
                f"{f['executed_step_rad_p95']:.3f} p95, {f['executed_step_rad_max']:.3f} max (rad)"
            )
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
