"""Push scenario (−50 N at the closed hand for 4 s, as a door closer pushes back) with the whole-body
compensation off, on (HSR-Force estimates → generator → shaper) and gt (true load): base drift and
body tilt side by side, and a plot. Target (issue 6): drift reduced by ≥ 50 % with `on`.
Also the chain's per-tick cost (target median ≤ 50 µs for generator + shaper).
Run: python benchmarks/compensation_push.py [--seeds 3] [--json docs/compensation/push.json]"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from fwbc.compensation.chain import CompensationChain
from fwbc.compensation.generator import generator_inputs
from fwbc.control.wbc import roll_pitch_from_quat_wxyz
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.record import record


def run(mode: str, seed: int, push_n: float, out: Path):
    chain = None if mode == "off" else CompensationChain.shipped()
    r = record("push", 6.0, seed, out / mode, push_n=push_n, compensation=mode, chain=chain, progress=False)
    st = read_stream(r.stream_path)
    on = (st["t_s"] >= 1.0) & (st["t_s"] < 5.0)
    p = st["gt_base_pos"]
    drift = np.linalg.norm(p[on][-1, :2] - p[on][0, :2])
    pitch = np.array([roll_pitch_from_quat_wxyz(q)[1] for q in st["gt_base_quat_wxyz"]])
    tilt = np.degrees(np.abs(pitch[on] - pitch[on][0]).max())
    return drift, tilt, st


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--push-n", type=float, default=-50.0)
    ap.add_argument("--plot", default="fwbc_out/compensation_push.png")
    add_json_arg(ap, "docs/compensation/push.json")
    a = ap.parse_args()
    res = {m: [] for m in ("off", "on", "gt")}
    streams = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.seeds):
            for m in res:
                d, t, st = run(m, seed, a.push_n, Path(tmp) / str(seed))
                res[m].append((d, t))
                streams.setdefault(m, st)
    print(f"push {a.push_n:+.0f} N at E for 4 s, {a.seeds} seeds (mean):")
    off = np.mean([d for d, _ in res["off"]])
    figs = {"push_n": a.push_n, "seeds": a.seeds}
    for m, v in res.items():
        d, t = np.mean([x for x, _ in v]), np.mean([y for _, y in v])
        figs[m] = {
            "base_drift_cm_per_seed": [100 * x for x, _ in v],
            "base_drift_cm": 100 * d,
            "max_pitch_change_deg": t,
        }
        figs[m]["drift_reduction_vs_off"] = 1 - d / off
        print(
            f"  compensation {m:<4} base drift {100 * d:6.2f} cm   max pitch change {t:5.2f} deg"
            f"   drift vs off {100 * (1 - d / off):+5.0f} %"
        )
    chain = CompensationChain.shipped()
    st = streams["on"]
    from fwbc.estimation.replay import samples_from_stream

    tau = chain.est.run(st)["tau_ext_hat"]
    gen_shaper, full = [], []
    for i, s in enumerate(samples_from_stream(st)):
        out = chain.step(s, st["base_cmd_nom"][i], tau_ext_override=tau[i])
        x, cues = generator_inputs(out.wrench_body, np.zeros(5), st["base_cmd_nom"][i], s.gripper_q, np.zeros(2))
        t0 = time.perf_counter()
        proposal = chain.gen(x[0], cues[0])
        chain.shaper.step(s.t_s, proposal, st["base_cmd_nom"][i], 0.0)
        t1 = time.perf_counter()
        chain.step(s, st["base_cmd_nom"][i], tau_ext_override=tau[i])
        t2 = time.perf_counter()
        gen_shaper.append((t1 - t0) * 1e6)
        full.append((t2 - t1) * 1e6)
    med, p99 = statistics.median, lambda v: np.percentile(v, 99)
    print(
        f"per tick, one core: generator + shaper median {med(gen_shaper):.0f} µs (p99 {p99(gen_shaper):.0f}), "
        f"target <= 50 µs;  whole chain without the estimator (descriptor, DLS projection, posture, generator, "
        f"shaper) median {med(full):.0f} µs (p99 {p99(full):.0f})"
    )
    figs["generator_shaper_us"] = {"median": med(gen_shaper), "p99": p99(gen_shaper)}
    figs["chain_without_estimator_us"] = {"median": med(full), "p99": p99(full)}
    write_figures(a.json, figs)
    _plot(streams, a.plot)


def _plot(streams, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for m, st in streams.items():
        p = st["gt_base_pos"]
        ax[0].plot(st["t_s"], 100 * np.linalg.norm(p[:, :2] - p[0, :2], axis=1), label=m)
        ax[1].plot(st["t_s"], np.degrees([roll_pitch_from_quat_wxyz(q)[1] for q in st["gt_base_quat_wxyz"]]), label=m)
        ax[2].plot(st["t_s"], st["comp_residual"][:, 0], label=m)
    ax[0].set_ylabel("base drift [cm]")
    ax[1].set_ylabel("pitch [deg]")
    ax[2].set_ylabel("Δvx residual [m/s]")
    ax[2].set_xlabel("time [s]")
    for x in ax:
        x.grid(alpha=0.3)
        x.axvspan(1.0, 5.0, color="tab:red", alpha=0.08)
        x.legend(fontsize=8)
    fig.suptitle("push at the hand: whole-body compensation off / on (HSR-Force) / gt")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"plot: {path}")


if __name__ == "__main__":
    main()
