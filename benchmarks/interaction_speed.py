"""Cost of the interaction interface.

Per 200 Hz tick: descriptor + buffer append + wrench projection (Pinocchio Jacobian + SVD DLS +
re-expression in B). Target: median ≤ 50 µs on one core.
Per policy query at π0.5 size (B = 1, H = 50, width 1024): history_at + force tokens + fused output
projection, beside the plain `nn.Linear` output projection in the same run.
Run: python benchmarks/interaction_speed.py [--json docs/interaction/interaction_speed.json]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from fwbc.eval.report import add_json_arg, write_figures
from fwbc.interaction import ContactDescriptor, InteractionBuffer, WrenchProjector
from fwbc.interaction.fusion import ForceFusedOutProj, ForceTokenConfig
from fwbc.sim.robot_sim import HOME_ARM_Q_RAD


def per_tick_us(n: int = 5000) -> dict[str, list[float]]:
    rng = np.random.default_rng(0)
    cd, buf, proj = ContactDescriptor(), InteractionBuffer(), WrenchProjector()
    q = HOME_ARM_Q_RAD + rng.uniform(-0.3, 0.3, (n, 6))
    tau = rng.normal(0, 2, (n, 6))
    out = {"descriptor": [], "buffer": [], "wrench": [], "total": []}
    for i in range(n):
        t0 = time.perf_counter()
        d, _ = cd.step(tau[i])
        t1 = time.perf_counter()
        buf.append(i * 0.005, d)
        t2 = time.perf_counter()
        proj.step(q[i], tau[i])
        t3 = time.perf_counter()
        for k, a, b in (("descriptor", t0, t1), ("buffer", t1, t2), ("wrench", t2, t3), ("total", t0, t3)):
            out[k].append((b - a) * 1e6)
    return out


@torch.inference_mode()
def per_query_ms(n: int = 50) -> tuple[list[float], ...]:
    torch.manual_seed(0)
    cfg = ForceTokenConfig(width=1024)
    base = torch.nn.Linear(1024, 32)
    fused = ForceFusedOutProj.from_linear(base, cfg)
    with torch.no_grad():
        fused.alpha_f.fill_(0.5)
    buf = InteractionBuffer()
    for i in range(40):
        buf.append(i * 0.005, [abs(np.sin(i)), 0.1])
    z = torch.randn(1, 50, 1024)
    plain, hist, tokens, step = [], [], [], []
    for _ in range(n):
        t0 = time.perf_counter()
        base(z)
        t1 = time.perf_counter()
        h = buf.history_at(0.195)
        v, m = torch.as_tensor(h.values, dtype=torch.float32)[None], torch.as_tensor(h.mask)[None]
        t2 = time.perf_counter()
        fused.set_force_context(v, m)
        fused(z)  # first denoising step: encodes the tokens (cached for the query)
        t3 = time.perf_counter()
        fused(z)  # every further denoising step: cross-attention + projection only
        t4 = time.perf_counter()
        plain.append((t1 - t0) * 1e3)
        hist.append((t2 - t1) * 1e3)
        tokens.append((t3 - t2) * 1e3)
        step.append((t4 - t3) * 1e3)
    return plain, hist, tokens, step


def main() -> None:
    ap = argparse.ArgumentParser()
    add_json_arg(ap, "docs/interaction/interaction_speed.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    r = per_tick_us()
    print("per 200 Hz tick (µs, one core, 5000 ticks):  median   p99")
    for k, v in r.items():
        print(f"  {k:<12}                              {statistics.median(v):6.1f} {np.percentile(v, 99):6.1f}")
    print("  target: total median <= 50 µs")
    plain, hist, tokens, step = per_query_ms()
    med = statistics.median
    print("per policy query, B=1, H=50, width 1024 (ms, one thread, median of 50):")
    print(f"  plain action_out_proj (nn.Linear), per denoising step   {med(plain):7.3f}")
    print(f"  history_at + tensors, once per query                    {med(hist):7.3f}")
    print(f"  fused projection, first step (encodes the force tokens) {med(tokens):7.3f}")
    print(f"  fused projection, each further step (tokens cached)     {med(step):7.3f}")
    total = med(hist) + med(tokens) + 9 * med(step) - 10 * med(plain)
    print(f"  added by the force path over a 10-step chunk            {total:7.3f}")
    figs = {f"per_tick_{k}_us": {"median": statistics.median(v), "p99": np.percentile(v, 99)} for k, v in r.items()}
    figs |= {
        "per_query_plain_out_proj_ms": med(plain),
        "per_query_history_ms": med(hist),
        "per_query_fused_first_step_ms": med(tokens),
        "per_query_fused_further_step_ms": med(step),
        "per_chunk_added_by_force_path_ms": total,
    }
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
