"""Size and CPU speed of the pi05_force CPU presets (tiny, small): parameters, one training step
(flow-matching forward + backward + AdamW, batch 16) and one chunk inference (batch 1, 10 Euler
steps), on one thread, every preset measured interleaved in the same process. `--image-px 64` adds
`small` at that model image size (`fwbc policy train --model-image-px`) as a further row.

Run: python benchmarks/policy_presets.py [--steps 20] [--threads 1] [--image-px 64] [--json docs/policy/presets.json]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import torch

from fwbc.eval.report import add_json_arg, write_figures

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
CAMERAS = ("base", "hand", "third")


def build(preset: str, batch_size: int, image_px: int | None = None):
    from lerobot.configs import FeatureType, PolicyFeature

    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy
    from fwbc.policy.train import make_config

    torch.manual_seed(0)
    cfg = make_config(preset, "estimated", **({"image_resolution": (image_px, image_px)} if image_px else {}))
    px = cfg.image_resolution[0]
    cfg.input_features = {"observation.state": PolicyFeature(FeatureType.STATE, (16,))}
    for cam in CAMERAS:
        cfg.input_features[f"observation.images.{cam}"] = PolicyFeature(FeatureType.VISUAL, (3, px, px))
    cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (16,))}
    policy = PI05ForcePolicy(cfg)
    policy.fusion.alpha_f.data.fill_(0.5)  # the force path is computed and trained

    def make_batch(b: int) -> dict:
        n = cfg.tokenizer_max_length
        out = {f"observation.images.{c}": torch.rand(b, 3, px, px) for c in CAMERAS}
        out |= {
            "observation.language.tokens": torch.randint(0, 300, (b, n)),
            "observation.language.attention_mask": torch.ones(b, n, dtype=torch.bool),
            "observation.interaction_est": torch.rand(b, 13, 2) * 4,
            "observation.interaction_est_mask": torch.ones(b, 13, dtype=torch.bool),
            "action": torch.randn(b, cfg.chunk_size, 16),
            "action_is_pad": torch.zeros(b, cfg.chunk_size, dtype=torch.bool),
        }
        return out

    opt = cfg.get_optimizer_preset().build(policy.get_optim_params())
    train_batch, query = make_batch(batch_size), make_batch(1)

    def step():
        policy.train()
        loss, _ = policy.forward(train_batch)
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    def infer():
        policy.eval()
        with torch.no_grad():
            policy.predict_action_chunk(query)

    return cfg, sum(p.numel() for p in policy.parameters()), step, infer


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--image-px", type=int, default=None, help="also time `small` at this model image size")
    add_json_arg(ap, "docs/policy/presets.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    presets = {p: build(p, args.batch) for p in ("tiny", "small")}
    if args.image_px:
        presets[f"small@{args.image_px}"] = build("small", args.batch, args.image_px)
    for _, _, step, infer in presets.values():  # warm-up
        for _ in range(2):
            step()
            infer()
    t_step = {p: [] for p in presets}
    t_inf = {p: [] for p in presets}
    for _ in range(args.steps):  # interleaved: every preset sees the same machine load
        for p, (_, _, step, infer) in presets.items():
            t0 = time.perf_counter()
            step()
            t_step[p].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            infer()
            t_inf[p].append(time.perf_counter() - t0)
    print(f"{args.threads} thread(s), batch {args.batch}, {args.steps} steps each, interleaved")
    base = statistics.median(t_step["tiny"])
    figs = {"threads": args.threads, "batch": args.batch, "steps": args.steps}
    for p, (cfg, n, _, _) in presets.items():
        s = statistics.median(t_step[p])
        figs[p] = {"parameters": n, "image_px": cfg.image_resolution[0], "train_step_ms": 1e3 * s}
        figs[p] |= {"steps_per_cpu_hour": 3600 / s, "chunk_inference_ms": 1e3 * statistics.median(t_inf[p])}
        print(
            f"  {p:8s} {n / 1e6:5.2f} M parameters, {cfg.image_resolution[0]} px: train step {s * 1e3:7.1f} ms "
            f"({1 / s:5.2f} steps/s, ×{s / base:.2f} tiny; {3600 / s:,.0f} steps per CPU-hour), "
            f"chunk inference {statistics.median(t_inf[p]) * 1e3:6.1f} ms"
        )

    write_figures(args.json, figs)


if __name__ == "__main__":
    main()
