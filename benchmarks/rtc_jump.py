"""Real-time chunking in closed loop: the jump of the arm targets at chunk switches (rad, summed over
the six joints) with and without LeRobot's RTC guidance, same policy, seed and fixed latency, and the
query cost of each (RTC backpropagates through the denoiser).
Run: python benchmarks/rtc_jump.py [--seconds 4] [--json docs/runtime/rtc_jump.json]"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from fwbc.eval.report import add_json_arg, write_figures  # noqa: E402
from fwbc.runtime.episode import rollout  # noqa: E402
from fwbc.runtime.log import chunk_switch_jumps_rad  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default="tiny_gt")
    ap.add_argument("--task", default="door")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--latency-ms", type=float, default=200.0)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--noise-scale", type=float, default=None, help="flow-matching noise (default: the checkpoint's)")
    ap.add_argument("--compensation", default="gt", choices=["off", "on", "gt"])
    add_json_arg(ap, "docs/runtime/rtc_jump.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    figs = {"policy": a.policy, "task": a.task, "seed": a.seed, "latency_ms": a.latency_ms, "seconds": a.seconds}
    figs |= {"noise_scale": a.noise_scale, "compensation": a.compensation}
    with tempfile.TemporaryDirectory() as tmp:
        for name, rtc in (("plain", False), ("rtc", True)):
            r = rollout(
                a.policy,
                a.task,
                a.seed,
                Path(tmp) / name,
                compensation="gt",
                latency_ms=a.latency_ms,
                max_seconds=a.seconds,
                rtc=rtc,
            )
            j = chunk_switch_jumps_rad(r["frames"])
            figs[name] = {"switches": len(j), "jump_rad_mean": j.mean(), "jump_rad_max": j.max()}
            figs[name]["query_wall_ms_median"] = r["query"]["wall_ms_median"]
            print(
                f"{name:<6} {len(j)} switches: jump {j.mean():.3f} rad mean, {j.max():.3f} max; "
                f"query {r['query']['wall_ms_median']} ms median"
            )
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
