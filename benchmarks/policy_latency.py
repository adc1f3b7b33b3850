"""Chunk inference latency of pi05_force (tiny preset, CPU) and the added cost of the force path.

Per query (batch 1, three 48 px cameras, 64 prompt tokens, chunk 15, 10 Euler steps):
- pi05_force with its force path open (α_f ≠ 0, a valid K = 13 history): force tokens once per query,
  fused attention at each denoising step;
- the same weights on plain π0.5's path (`action_out_proj` an `nn.Linear`; LeRobot's PI05Policy
  `predict_action_chunk`), measured interleaved in the same process.
Targets: tiny chunk ≤ 30 ms (the 15 Hz period is 66 ms); force-path overhead ≤ 5 %.
`--instrument` also times the force path's pieces alone (median of `--n` calls each): the input
checks and context (`_set_force_context`), the per-query constants (force tokens, gate and the
folded attention, `_inference_cache`), and one fused output projection against the plain Linear
on the same Z (the per-Euler-step cost). `--json PATH` writes every figure.
Run: python benchmarks/policy_latency.py [--n 200] [--instrument] [--json docs/policy/latency.json]
"""

from __future__ import annotations

import argparse
import copy
import logging
import statistics
import time

import torch
from torch import nn

from fwbc.eval.report import add_json_arg, write_figures

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)


def build(threads: int):
    from lerobot.configs import FeatureType, PolicyFeature

    from fwbc.policy.configuration_pi05_force import tiny_config
    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    cfg = tiny_config(force_source="estimated")
    px = cfg.image_resolution[0]
    cfg.input_features = {"observation.state": PolicyFeature(FeatureType.STATE, (16,))}
    for cam in ("base", "hand", "third"):
        cfg.input_features[f"observation.images.{cam}"] = PolicyFeature(FeatureType.VISUAL, (3, px, px))
    cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (16,))}
    force = PI05ForcePolicy(cfg).eval()
    force.fusion.alpha_f.data.fill_(1.0)  # open: the force path is computed
    plain = copy.deepcopy(force)
    fused = plain.model.action_out_proj
    lin = nn.Linear(fused.in_features, fused.out_features)
    lin.load_state_dict({"weight": fused.weight.detach(), "bias": fused.bias.detach()})
    plain.model.action_out_proj = lin
    n = cfg.tokenizer_max_length
    batch = {f"observation.images.{c}": torch.rand(1, 3, px, px) for c in ("base", "hand", "third")}
    batch |= {
        "observation.language.tokens": torch.randint(0, 300, (1, n)),
        "observation.language.attention_mask": torch.ones(1, n, dtype=torch.bool),
        "observation.interaction_est": torch.rand(1, 13, 2) * 4,
        "observation.interaction_est_mask": torch.ones(1, 13, dtype=torch.bool),
    }
    return cfg, force, plain, batch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--instrument", action="store_true", help="also time the force path's pieces alone")
    add_json_arg(ap, "docs/policy/latency.json")
    args = ap.parse_args()
    from lerobot.policies.pi05.modeling_pi05 import PI05Policy

    cfg, force, plain, batch = build(args.threads)
    n_params = sum(p.numel() for p in force.parameters())
    runs = {
        "pi05_force": lambda: force.predict_action_chunk(batch),
        "pi05": lambda: PI05Policy.predict_action_chunk(plain, batch),
    }
    for f in runs.values():  # warm-up
        for _ in range(5):
            f()
    t = {k: [] for k in runs}
    for _ in range(args.n):  # interleaved: both see the same machine load
        for k, f in runs.items():
            t0 = time.perf_counter()
            f()
            t[k].append((time.perf_counter() - t0) * 1e3)
    med = {k: statistics.median(v) for k, v in t.items()}
    p90 = {k: sorted(v)[int(0.9 * len(v))] for k, v in t.items()}
    print(
        f"tiny preset: {n_params / 1e6:.2f} M parameters, chunk {cfg.chunk_size}, "
        f"{cfg.num_inference_steps} Euler steps, "
        f"{args.threads} thread(s), {args.n} queries each"
    )
    for k in runs:
        print(f"  {k:11s} chunk latency median {med[k]:.2f} ms, p90 {p90[k]:.2f} ms")
    print(f"  force-path overhead: {100 * (med['pi05_force'] / med['pi05'] - 1):+.1f} % (median), target ≤ 5 %")
    print(f"  target ≤ 30 ms per chunk: {'met' if med['pi05_force'] <= 30 else 'NOT met'}")
    res = {
        "parameters_m": round(n_params / 1e6, 3),
        "chunk_ms_median": {k: round(v, 3) for k, v in med.items()},
        "chunk_ms_p90": {k: round(v, 3) for k, v in p90.items()},
        "force_path_overhead_pct": round(100 * (med["pi05_force"] / med["pi05"] - 1), 2),
    }
    if args.instrument:
        res["pieces_ms_median"] = pieces = instrument(cfg, force, plain, batch, args.n)
        pieces["plain_chunk_per_euler_step"] = round(med["pi05"] / cfg.num_inference_steps, 4)
        for k, v in pieces.items():
            print(f"  {k:28s} {v:.4f} ms")
    write_figures(args.json, res)


def _median_ms(f, n: int) -> float:
    for _ in range(5):
        f()
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        t.append((time.perf_counter() - t0) * 1e3)
    return round(statistics.median(t), 4)


@torch.no_grad()
def instrument(cfg, force, plain, batch, n: int) -> dict:
    """The force path's pieces, each alone on the query's real inputs."""
    fusion = force.fusion
    z = torch.randn(1, cfg.chunk_size, fusion.in_features)

    def checks():
        force._set_force_context(batch)

    def constants():
        fusion._token_cache = None
        fusion._inference_cache()

    force._set_force_context(batch)
    out = {
        "input_checks_per_query": _median_ms(checks, n),
        "constants_per_query": _median_ms(constants, n),
        "fused_proj_per_euler_step": _median_ms(lambda: fusion(z), n),
        "plain_linear_per_euler_step": _median_ms(lambda: plain.model.action_out_proj(z), n),
    }
    fusion.set_force_context(None)
    out["added_per_euler_step"] = round(out["fused_proj_per_euler_step"] - out["plain_linear_per_euler_step"], 4)
    return out


if __name__ == "__main__":
    main()
