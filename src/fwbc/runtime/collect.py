"""`fwbc collect`: scripted-teleoperation episodes → the WL&Arm-Sim dataset (layout and crash
safety: `fwbc.data.collect`). Each episode runs through the one control loop (`run_episode`)."""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.data.collect import (
    EpisodeSummary,
    OrderedExport,
    append_manifest,
    export_lerobot,
    read_manifest,
    write_manifest,
)
from fwbc.data.pool import map_unordered
from fwbc.runtime.actors import DaggerExec, NoiseInjection
from fwbc.runtime.episode import run_episode
from fwbc.runtime.tasks import TASKS

PAPER_MIX = {
    "pick_place": 0.41,
    "wipe": 0.25,
    "door": 0.16,
    "door_no_closer": 0.05,
    "excite": 0.05,
    "calib": 0.05,
    "touch": 0.03,
}
# The stage-success benchmark's tasks only (issues 14/15): the policies are trained where force matters.
FORCE_MIX = {"door": 0.45, "door_no_closer": 0.1, "wipe": 0.45}
MIXES = {"paper": PAPER_MIX, "force": FORCE_MIX}


# an episode's camera frames take ≈ 9 ms each to export against ≈ 27 ms each to run (door, three 64 px
# cameras, docs/dataset.md), so one process that runs episodes and exports everyone's keeps up with
# about three workers
STREAMED_EXPORT_MAX_WORKERS = 3


def plan_episodes(task: str | None, mix: str | None, n: int, seed: int) -> list[tuple[int, str, int]]:
    """[(episode index, task, seed)] — deterministic, so `--resume` re-derives the same plan."""
    if n <= 0:
        raise ValueError(f"--episodes must be positive, got {n}")
    if mix is not None:
        if mix not in MIXES:
            raise ValueError(f"unknown mix {mix!r}; choose one of {', '.join(MIXES)}")
        names = list(MIXES[mix])
        quota = np.array([MIXES[mix][k] for k in names]) * n
        counts = np.floor(quota).astype(int)
        for i in np.argsort(-(quota - counts))[: n - counts.sum()]:  # largest remainders
            counts[i] += 1
        order = [name for name, c in zip(names, counts, strict=True) for _ in range(c)]
        rng = np.random.default_rng(seed)
        rng.shuffle(order)
    else:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        order = [task] * n
    return [(i, name, seed * 100_003 + i) for i, name in enumerate(order)]


def collect(
    out_dir: str | os.PathLike,
    *,
    task: str | None = None,
    mix: str | None = None,
    episodes: int = 1,
    seed: int = 0,
    resume: bool = False,
    cameras: bool = True,
    image_px: int = 96,
    variant: str = "",
    export: bool = True,
    progress: bool = True,
    workers: int = 1,
    task_params: tuple[str, ...] = (),
    dagger: str | None = None,
    ray_address: str | None = None,
    max_seconds: float | None = None,
    inject_noise: str = "",
    dagger_exec: DaggerExec | None = None,
) -> list[dict]:
    """Run the plan's missing episodes (in `workers` processes when > 1, or as Ray tasks with
    `ray_address`: a cluster address, or "local"; OUT must then be a folder every node sees) and export the LeRobot
    dataset. Every finished episode is in manifest.jsonl at once (a crash loses only the episodes in
    progress); at the end the manifest is rewritten in episode order, so the folder is the same,
    file for file, whatever the number of workers. `max_seconds` caps each episode below its task's
    time limit (DAgger rounds: a policy that stalls would otherwise fill the round with one state).
    `inject_noise` (a `NoiseInjection` spec): DART demonstrations, the operator's executed command
    perturbed and its clean action recorded. `dagger_exec`: how the DAgger policy executes."""
    if max_seconds is not None and not max_seconds > 0:
        raise ValueError(f"--max-seconds must be > 0, got {max_seconds}")
    if workers < 1:
        raise ValueError(f"--workers must be ≥ 1, got {workers}")
    noise = NoiseInjection.parse(inject_noise)  # a bad spec fails before any work
    dagger_exec = dagger_exec or DaggerExec()
    if dagger_exec.active and not dagger:
        raise ValueError("--n-action-steps, --noise-scale and --latency-ms set how a --dagger policy executes")
    if noise.active and dagger:
        raise ValueError("--inject-noise perturbs the operator's own demonstrations; with --dagger the policy drives")
    out = Path(out_dir)
    plan = plan_episodes(task, mix, episodes, seed)
    done = read_manifest(out)
    if done and not resume:
        raise ValueError(f"{out} already holds {len(done)} episodes: pass --resume to continue, or a new --out")
    meta = {
        "task": task,
        "mix": mix,
        "episodes": episodes,
        "seed": seed,
        "cameras": cameras,
        "image_px": image_px,
        "variant": variant,
        "task_params": list(task_params),
        "dagger": str(dagger or ""),
        "max_seconds": max_seconds,
        "inject_noise": noise.spec() if noise.active else "",
        "dagger_exec": asdict(dagger_exec) if dagger_exec.active else None,
    }
    meta_path = out / "collect.json"
    if resume and meta_path.exists():
        old = json.loads(meta_path.read_text())
        # keys older folders do not have
        defaults = {"task_params": [], "dagger": "", "max_seconds": None, "inject_noise": "", "dagger_exec": None}
        if {k: old.get(k, defaults.get(k)) for k in meta} != meta:
            raise ValueError(f"{out}: --resume with different settings than the first run: {old} vs {meta}")
    out.mkdir(parents=True, exist_ok=True)
    meta_path.write_text(json.dumps(meta, indent=2))
    for stray in list(out.glob("*/*.tmp*")):  # the episode a crash interrupted
        stray.unlink()
    have = {row["episode"] for row in done}
    todo = [
        (
            ep,
            name,
            ep_seed,
            out,
            cameras,
            image_px,
            variant,
            tuple(task_params),
            dagger,
            max_seconds,
            noise,
            dagger_exec,
        )
        for ep, name, ep_seed in plan
        if ep not in have
    ]
    # the export is written by this process while the episodes run (it would otherwise follow them);
    # with images and many workers or Ray it is sharded at the end instead (export_lerobot): this process,
    # itself one of the workers, would not keep up with exporting everyone's camera frames
    streaming = export and (not cameras or (not ray_address and workers <= STREAMED_EXPORT_MAX_WORKERS))
    exporter = OrderedExport(out, image_px if cameras else None, [ep for ep, _, _ in plan]) if streaming else None
    for row in sorted(done, key=lambda r: r["episode"]) if exporter else ():
        exporter.offer(row)
    bar = tqdm(
        total=len(todo), desc=f"collect ({workers} worker{'s' * (workers > 1)})", unit="episode", disable=not progress
    )
    ok = 0
    record = partial(append_manifest, out)  # as soon as an episode is done, whichever process ran it
    for summary in map_unordered(_one_episode, todo, workers, ray_address=ray_address, on_result=record):
        if exporter:
            exporter.offer(asdict(summary))
        ok += int(summary.success)
        bar.update(1)
        rate = bar.n / max(bar.format_dict["elapsed"], 1e-9) * 3600
        bar.set_postfix(success=f"{ok}/{bar.n}", per_h=f"{rate:.0f}")
    bar.close()
    rows = sorted(read_manifest(out), key=lambda r: r["episode"])
    write_manifest(out, rows)
    if exporter:
        exporter.finish()
    elif export:
        export_lerobot(out, rows, image_px if cameras else None, workers=workers)
    return rows


def _one_episode(job) -> EpisodeSummary:
    ep, name, ep_seed, out, cameras, image_px, variant, task_params, dagger, max_seconds, noise, dagger_exec = job
    return run_episode(
        name,
        ep,
        ep_seed,
        out,
        cameras=cameras,
        image_px=image_px,
        variant=variant,
        task_params=task_params,
        dagger=dagger,
        max_seconds=max_seconds,
        noise=noise if noise.active else None,
        dagger_exec=dagger_exec,
    )
