"""`fwbc policy train`: fine-tune pi05_force on a WL&Arm-Sim folder, with checkpoint/resume.

The loop is LeRobot's recipe (π0.5's AdamW + cosine-with-warmup presets, its processors, the
policy's own flow-matching `forward`) under Hugging Face Accelerate, so the same command runs on a
CPU, one GPU, or many GPUs / nodes (`accelerate launch -m fwbc.cli policy train …`). It is written
here rather than calling `lerobot-train` because each frame also carries the estimated force history
rebuilt from the 200 Hz stream (fwbc.policy.data); with `--force gt` LeRobot's own script works too
(docs/policy.md).

Checkpoints (`OUT/last/`, replaced atomically every `save_every` steps and at the end):
  pretrained_model/  config.json + model.safetensors (policy.save_pretrained) + dataset_stats.safetensors
  training_state/    optimizer (LeRobot's safetensors format), scheduler, step and seed (JSON)
With `ema_decay` > 0 the pretrained model holds the weights' exponential moving average (what is
evaluated and shipped) and training_state/raw_model.safetensors the raw weights the optimizer
continues from.
`--resume` continues the optimizer, scheduler and step exactly; the data order after a resume is a
fresh shuffle seeded by (seed, step).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, load_model, save_file, save_model
from tqdm import tqdm

from fwbc.data.checkpoint import SHIPPED, shipped
from fwbc.policy.augment import parse_augment
from fwbc.policy.configuration_pi05_force import PI05ForceConfig, force_keys, small_config, tiny_config
from fwbc.policy.data import PolicyDataError, PolicyDataset, episodes_of_tasks, split_episodes, train_stats

ACTION_GROUPS = {"arm": list(range(0, 6)), "gripper": [6], "base": [7, 8, 9]}


@dataclass
class TrainArgs:
    data: str
    out: str
    preset: str = "tiny"
    force: str = "estimated"
    steps: int = 1500
    batch: int = 16
    seed: int = 0
    save_every: int = 250
    heldout_fraction: float = 0.2
    num_workers: int = 0
    resume: bool = False
    estimator: str | None = None
    pretrained: str | None = None  # a π0.5 / pi05_force checkpoint to start from (strictly loaded)
    tokenizer: str | None = None  # tokenizer name or folder (default: tiny → bundled, pi05 → PaliGemma's)
    gradient_checkpointing: bool = False  # recompute activations in backward (needed for pi05 on one GPU)
    extra_data: tuple[str, ...] = ()  # more `fwbc collect` folders (e.g. DAgger rounds), each split the same way
    tasks: tuple[str, ...] = ()  # train on these tasks' episodes only (empty: all), after each folder's split
    state_drop: tuple[str, ...] = ()  # observation.state names hidden from the policy (config.state_drop_dims)
    memory: tuple[str, ...] = ()  # memory features the policy reads (config.memory_features), e.g. gripper_held
    in_memory: bool = False  # serve frames from memory (PolicyDataset(in_memory=True)): CPU presets
    ema_decay: float = 0.0  # > 0: the checkpoint's weights are an exponential moving average (issue 14)
    augment: str = ""  # training-time image augmentation, e.g. "shift=4,brightness=0.2" (fwbc.policy.augment)
    model_image_px: int | None = None  # CPU presets: the size π0.5 resizes camera images to (default 48)
    relative_arm: bool = False  # arm joint targets relative to the measured joints (π0.5's relative actions)
    progress: bool = True


def make_config(preset: str, force: str, **overrides) -> PI05ForceConfig:
    if preset == "tiny":
        return tiny_config(force_source=force, **overrides)
    if preset == "small":  # the cosine decay spans the run (set by `train` from --steps)
        return small_config(force_source=force, **overrides)
    if preset == "pi05":  # the real size (gemma_2b + gemma_300m), bfloat16 weights, 224 px, chunk 15
        return PI05ForceConfig(force_source=force, dtype="bfloat16", chunk_size=15, n_action_steps=8, **overrides)
    raise ValueError(f"unknown preset {preset!r} (tiny, small, pi05)")


def set_features(cfg: PI05ForceConfig, meta) -> None:
    from lerobot.configs import FeatureType
    from lerobot.utils.feature_utils import dataset_to_policy_features

    feats = dataset_to_policy_features(meta.features)
    cfg.output_features = {k: f for k, f in feats.items() if f.type is FeatureType.ACTION}
    cfg.input_features = {k: f for k, f in feats.items() if f.type is not FeatureType.ACTION}
    cfg.action_groups = dict(ACTION_GROUPS)


# the action dims that stay absolute with --relative-arm (name tokens, LeRobot's exclude_joints)
ABSOLUTE_WITH_RELATIVE_ARM = ["gripper", "base_", "ee_"]


def set_relative_arm(cfg: PI05ForceConfig, meta) -> None:
    """Arm joint targets relative to the measured arm joints (π0.5's `use_relative_actions`): in
    contact the target's offset from where the board stops the hand is what sets the force (PD:
    τ = Kp·(q_des − q)), so a press of the right depth is one constant offset wherever the board is.
    The gripper, base command and E pose stay absolute."""
    from fwbc.policy.processor_pi05_force import relative_action_mask

    names = list(meta.features["action"]["names"])
    state = list(meta.features["observation.state"]["names"])
    cfg.use_relative_actions = True
    cfg.relative_exclude_joints = list(ABSOLUTE_WITH_RELATIVE_ARM)
    cfg.action_feature_names = names
    mask = relative_action_mask(cfg)  # LeRobot subtracts the state dim of the same index
    rel = [n for n, m in zip(names, mask, strict=False) if m]
    arm_first = mask[:6] == [True] * 6 and not any(mask[6:]) and state[:6] == [f"arm_q_{i}" for i in range(1, 7)]
    if len(mask) > len(state) or not arm_first:
        raise ValueError(f"--relative-arm needs the arm targets first and the arm joints first in the state; got {rel}")


def state_dims(meta, names) -> list[int]:
    """Indices of observation.state names (refused with the valid names if one is unknown)."""
    all_names = list(meta.features["observation.state"]["names"])
    unknown = [n for n in names if n not in all_names]
    if unknown:
        raise ValueError(f"unknown observation.state names {unknown}; valid: {', '.join(all_names)}")
    return sorted(all_names.index(n) for n in names)


def stats_to_tensors(stats: dict) -> dict[str, torch.Tensor]:
    return {
        f"{k}/{s}": torch.as_tensor(v, dtype=torch.float32).contiguous()
        for k, d in stats.items()
        for s, v in d.items()
        if s != "count"
    }


def tensors_to_stats(flat: dict[str, torch.Tensor]) -> dict[str, dict[str, torch.Tensor]]:
    out: dict[str, dict[str, torch.Tensor]] = {}
    for key, v in flat.items():
        k, s = key.rsplit("/", 1)
        out.setdefault(k, {})[s] = v
    return out


class WeightEMA:
    """Exponential moving average of the trainable weights (the decay ramps up as
    (1 + n)/(10 + n) over the first updates, so early averages are not dominated by the init)."""

    def __init__(self, model, decay: float, updates: int = 0):
        self.decay, self.updates = float(decay), int(updates)
        self.shadow = {k: v.detach().clone() for k, v in model.state_dict().items() if v.dtype.is_floating_point}

    @torch.no_grad()
    def update(self, model) -> None:
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for k, v in model.state_dict().items():
            if k in self.shadow:
                self.shadow[k].lerp_(v.detach(), 1.0 - d)

    @torch.no_grad()
    def swap(self, model) -> None:
        """Exchange the model's weights and the average (call twice to restore)."""
        state = model.state_dict()
        for k, v in self.shadow.items():
            tmp = state[k].detach().clone()
            state[k].copy_(v)
            v.copy_(tmp)


def save_checkpoint(
    out: Path, policy, optimizer, scheduler, step: int, args: TrainArgs, stats: dict, ema: WeightEMA | None = None
) -> Path:
    from lerobot.optim.optimizers import save_optimizer_state
    from lerobot.optim.schedulers import save_scheduler_state

    tmp = out / "last.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "training_state").mkdir(parents=True)
    if ema is not None:
        save_model(policy, str(tmp / "training_state" / "raw_model.safetensors"))  # handles tied weights
        ema.swap(policy)
        try:
            policy.save_pretrained(tmp / "pretrained_model")
        finally:
            ema.swap(policy)
    else:
        policy.save_pretrained(tmp / "pretrained_model")
    save_file(stats_to_tensors(stats), str(tmp / "pretrained_model" / "dataset_stats.safetensors"))
    save_processors(policy.config, stats, tmp / "pretrained_model")
    save_optimizer_state(optimizer, tmp / "training_state")
    save_scheduler_state(scheduler, tmp / "training_state")
    state = {
        "step": step,
        "steps_planned": args.steps,  # so that a reader can tell an unfinished run's checkpoint (load_policy)
        "seed": args.seed,
        "force": args.force,
        "preset": args.preset,
        "data": [str(d) for d in (args.data, *args.extra_data)],
        "tasks": list(args.tasks),
        "ema_decay": args.ema_decay,
        "ema_updates": ema.updates if ema is not None else 0,
        "augment": args.augment,
        "relative_arm": args.relative_arm,
    }
    (tmp / "training_state" / "training_step.json").write_text(json.dumps(state, indent=2))
    final = out / "last"
    if final.exists():
        old = out / "last.old"
        if old.exists():
            shutil.rmtree(old)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old)
    else:
        os.replace(tmp, final)
    return final


def save_processors(cfg: PI05ForceConfig, stats: dict, folder: Path) -> None:
    """LeRobot's processor files beside the weights (policy_{pre,post}processor.json + normaliser state),
    so LeRobot's own tools (`lerobot-eval --policy.path=…`) load the checkpoint as it was trained."""
    from fwbc.policy.processor_pi05_force import make_pi05_force_pre_post_processors

    pre, post = make_pi05_force_pre_post_processors(cfg, stats)
    pre.save_pretrained(folder)
    post.save_pretrained(folder)


def resolve_checkpoint(checkpoint: str | os.PathLike) -> Path:
    """The pretrained_model folder of a `fwbc policy train` checkpoint (OUT, OUT/last or
    OUT/last/pretrained_model), or of a shipped one by name ("tiny_estimated", …)."""
    p = Path(checkpoint)
    if not p.exists() and str(checkpoint) in SHIPPED:
        p = shipped(str(checkpoint))
    for cand in (p, p / "pretrained_model", p / "last" / "pretrained_model"):
        if (cand / "model.safetensors").exists() and (cand / "dataset_stats.safetensors").exists():
            return cand
    raise FileNotFoundError(f"{checkpoint}: no pi05_force checkpoint (model.safetensors + dataset_stats)")


def checkpoint_step(checkpoint: str | os.PathLike) -> dict | None:
    """{"step", "steps_planned"} of a checkpoint from its run's training_state (None for a folder
    without one, e.g. a shipped checkpoint; steps_planned is None for runs older than the key)."""
    state_file = resolve_checkpoint(checkpoint).parent / "training_state" / "training_step.json"
    if not state_file.exists():
        return None
    state = json.loads(state_file.read_text())
    return {"step": int(state["step"]), "steps_planned": state.get("steps_planned")}


def load_policy(checkpoint: str | os.PathLike, warn_unfinished: bool = True):
    """(policy, preprocessor, postprocessor) from a checkpoint folder or shipped name (resolve_checkpoint).
    Warns when the folder is a run's intermediate checkpoint (step < the steps it was started for):
    evaluating a run that is still training gives figures of a policy nobody meant to ship."""
    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy
    from fwbc.policy.processor_pi05_force import make_pi05_force_pre_post_processors

    p = resolve_checkpoint(checkpoint)
    state = checkpoint_step(p) if warn_unfinished else None
    if state and state["steps_planned"] is not None and state["step"] < state["steps_planned"]:
        warnings.warn(
            f"{checkpoint}: checkpoint of step {state['step']} of {state['steps_planned']} "
            "(its training has not finished or was interrupted)",
            stacklevel=2,
        )
    policy = PI05ForcePolicy.from_pretrained(p, local_files_only=True)
    stats = tensors_to_stats(load_file(str(p / "dataset_stats.safetensors")))
    pre, post = make_pi05_force_pre_post_processors(policy.config, stats)
    return policy, pre, post


def _fit_force_normalisation(policy, ds, cfg: PI05ForceConfig) -> None:
    """The encoder's channel statistics from the training episodes' histories (never held-out ones),
    over one PolicyDataset or a list of them."""
    if cfg.force_batch_keys is None:
        return
    parts = ds if isinstance(ds, list) else [ds]
    vals, mask = zip(*(_force_histories(d, cfg) for d in parts), strict=True)
    policy.fusion.encoder.fit_normalisation(torch.cat(vals), torch.cat(mask))


def _force_histories(ds: PolicyDataset, cfg: PI05ForceConfig) -> tuple[torch.Tensor, torch.Tensor]:
    vk, mk = force_keys(cfg.force_source)
    if ds.memory is not None:  # the same training episodes, without reading columns through LeRobot (minutes)
        eps = ds.memory[0]
        if cfg.force_source == "estimated":
            vals = torch.cat([torch.from_numpy(ds.est[f["episode"]][0]) for f in eps])
            mask = torch.cat([torch.from_numpy(ds.est[f["episode"]][1]) for f in eps])
        else:
            vals = torch.cat([torch.from_numpy(f["interaction_gt"]) for f in eps]).float()
            mask = torch.cat([torch.from_numpy(f["interaction_gt_mask"]) for f in eps]).bool()
        return vals, mask
    # only the training episodes; the numpy view reads these columns without decoding the images
    keys = ["fwbc_episode"] if cfg.force_source == "estimated" else [vk, mk]  # the estimate is not a column
    col = ds.lerobot.hf_dataset.with_format("numpy", columns=keys)
    if cfg.force_source == "estimated":
        episodes = {int(e) for e in np.asarray(col["fwbc_episode"]).flatten()}
        vals = torch.cat([torch.from_numpy(ds.est[e][0]) for e in sorted(episodes)])
        mask = torch.cat([torch.from_numpy(ds.est[e][1]) for e in sorted(episodes)])
    else:
        vals = torch.from_numpy(np.asarray(col[vk])).float().reshape(-1, cfg.force_k, cfg.force_channels)
        mask = torch.from_numpy(np.asarray(col[mk])).bool().reshape(-1, cfg.force_k)
    return vals, mask


def train(args: TrainArgs) -> Path:
    from accelerate import Accelerator
    from accelerate.utils import DistributedDataParallelKwargs

    from fwbc.policy.modeling_pi05_force import PI05ForcePolicy, load_strict
    from fwbc.policy.processor_pi05_force import make_pi05_force_pre_post_processors, relative_action_mask

    augment = parse_augment(args.augment)  # a bad spec fails before any work
    out = Path(args.out)
    last = out / "last"
    if last.exists() and not args.resume:
        raise FileExistsError(f"{last} exists: pass --resume to continue it, or choose another --out")
    # unused parameters exist by design (PaliGemma's LM head; the force modules with --force none)
    ddp = DistributedDataParallelKwargs(find_unused_parameters=True)
    accelerator = Accelerator(cpu=not torch.cuda.is_available(), kwargs_handlers=[ddp])
    torch.manual_seed(args.seed)
    probe = PolicyDataset(args.data, 1, progress=args.progress, with_estimated=False)
    train_eps, _ = split_episodes(probe.meta.total_episodes, args.heldout_fraction)
    train_eps = episodes_of_tasks(args.data, train_eps, args.tasks)  # the held-out split is by index, before it
    if not train_eps:
        raise PolicyDataError(f"{args.data}: no training episodes of task(s) {', '.join(args.tasks)}")
    start_step = 0
    ema = None
    if args.resume and last.exists():
        state = json.loads((last / "training_state" / "training_step.json").read_text())
        was = (state["force"], state["preset"], state.get("ema_decay", 0.0), parse_augment(state.get("augment", "")))
        if was != (args.force, args.preset, args.ema_decay, augment):  # the same augmentation, however spelled
            raise ValueError(
                f"{last} was trained with force={state['force']}, preset={state['preset']}, "
                f"ema_decay={state.get('ema_decay', 0.0)}, augment={state.get('augment', '')!r}"
            )
        start_step = int(state["step"])
        if bool(state.get("relative_arm", False)) != args.relative_arm:
            raise ValueError(f"{last} was trained with relative_arm={state.get('relative_arm', False)}")
        if start_step >= args.steps:  # already finished: nothing to load or train
            return last
        policy, _, _ = load_policy(last, warn_unfinished=False)
        cfg = policy.config
        if args.ema_decay > 0:  # the loaded weights are the average: it resumes as the EMA, raw weights underneath
            ema = WeightEMA(policy, args.ema_decay, int(state["ema_updates"]))
            raw = str(last / "training_state" / "raw_model.safetensors")
            missing, unexpected = load_model(policy, raw, strict=False)
            if missing or unexpected:
                raise ValueError(f"{last}: raw weights do not match (missing {missing}, unexpected {unexpected})")
    else:
        extra = {"tokenizer_name": args.tokenizer} if args.tokenizer else {}
        extra["gradient_checkpointing"] = args.gradient_checkpointing
        extra["memory_features"] = list(args.memory)  # checked by the config
        if args.model_image_px is not None:
            px, patch = int(args.model_image_px), tiny_config().tiny_patch_size
            if args.preset == "pi05" or px <= 0 or px % patch:
                raise ValueError(f"--model-image-px {px}: a positive multiple of the {patch} px patch (tiny, small)")
            extra["image_resolution"] = (px, px)
        if args.preset == "small":
            extra["scheduler_decay_steps"], extra["scheduler_warmup_steps"] = args.steps, min(200, args.steps // 10)
        cfg = make_config(args.preset, args.force, device=str(accelerator.device), **extra)
        set_features(cfg, probe.meta)
        cfg.state_drop_dims = state_dims(probe.meta, args.state_drop)
        if args.relative_arm:
            set_relative_arm(cfg, probe.meta)
        policy = PI05ForcePolicy(cfg)
        if args.pretrained:
            from safetensors.torch import load_file as load_weights

            load_strict(policy, load_weights(str(Path(args.pretrained) / "model.safetensors")), args.pretrained)
    if args.ema_decay > 0 and ema is None:
        ema = WeightEMA(policy, args.ema_decay)
    parts, more = [], []
    for folder in (args.data, *args.extra_data):  # each folder keeps its own held-out episodes
        if folder == args.data:
            p, eps = probe, train_eps
        else:
            p = PolicyDataset(folder, 1, progress=args.progress, with_estimated=False)
            if p.meta.features != probe.meta.features:
                raise ValueError(f"{folder}: its features differ from {args.data}'s (another camera size or schema)")
            eps, _ = split_episodes(p.meta.total_episodes, args.heldout_fraction)
            eps = episodes_of_tasks(folder, eps, args.tasks)
            if not eps:  # a folder with none of these tasks adds nothing
                continue
            more.append((p.lerobot.hf_dataset, eps))
        parts.append(
            PolicyDataset(
                folder,
                cfg.chunk_size,
                episodes=eps,
                estimator=args.estimator,
                progress=args.progress,
                with_estimated=cfg.force_source == "estimated",
                in_memory=args.in_memory,
            )
        )
    ds = parts[0] if len(parts) == 1 else torch.utils.data.ConcatDataset(parts)
    stats = train_stats(  # never the held-out episodes
        probe.meta, probe.lerobot.hf_dataset, train_eps, more, relative_action_mask(cfg), cfg.chunk_size
    )
    if start_step == 0:
        _fit_force_normalisation(policy, parts, cfg)
        if ema is not None:  # the fitted statistics are buffers: the average starts from them
            ema = WeightEMA(policy, args.ema_decay)
    pre, _ = make_pi05_force_pre_post_processors(cfg, stats)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    scheduler = cfg.get_scheduler_preset().build(optimizer, num_training_steps=args.steps)
    if start_step:
        from lerobot.optim.optimizers import load_optimizer_state
        from lerobot.optim.schedulers import load_scheduler_state

        load_optimizer_state(optimizer, last / "training_state")
        load_scheduler_state(scheduler, last / "training_state")
    gen = torch.Generator().manual_seed(args.seed * 100_003 + start_step)
    loader = torch.utils.data.DataLoader(
        ds, batch_size=args.batch, shuffle=True, generator=gen, num_workers=args.num_workers, drop_last=True
    )
    if len(loader) == 0:
        raise ValueError(f"{args.data}: {len(ds)} training frames, fewer than one batch of {args.batch}")
    policy, optimizer, loader, scheduler = accelerator.prepare(policy, optimizer, loader, scheduler)
    torch.manual_seed(args.seed + start_step)  # flow-matching noise and time after a resume
    aug_gen = torch.Generator().manual_seed(args.seed * 100_019 + start_step)
    clip = cfg.optimizer_grad_clip_norm
    step = start_step
    bar = tqdm(total=args.steps, initial=step, desc=f"train pi05_force ({args.force})", disable=not args.progress)
    policy.train()
    losses: list[float] = []
    while step < args.steps:
        for batch in loader:
            batch = pre(augment(batch, aug_gen))
            loss, _ = policy.forward(batch)
            accelerator.backward(loss)
            if clip and math.isfinite(clip):
                accelerator.clip_grad_norm_(policy.parameters(), clip)
            optimizer.step()
            scheduler.step()
            optimizer.zero_grad(set_to_none=True)
            if ema is not None:
                ema.update(accelerator.unwrap_model(policy))
            step += 1
            losses.append(float(loss.detach()))
            bar.update(1)
            bar.set_postfix(loss=f"{sum(losses[-50:]) / len(losses[-50:]):.4f}")
            if step % args.save_every == 0 or step >= args.steps:
                if accelerator.is_main_process:
                    save_checkpoint(out, accelerator.unwrap_model(policy), optimizer, scheduler, step, args, stats, ema)
                accelerator.wait_for_everyone()
            if step >= args.steps:
                break
    bar.close()
    if accelerator.is_main_process:
        log = out / "train_log.jsonl"
        with log.open("a") as f:
            f.write(json.dumps({"start_step": start_step, "end_step": step, "loss_last50": losses[-50:]}) + "\n")
    return last
