"""Whole episodes through the one loop: a scripted-operator demonstration (`run_episode`, what
`fwbc collect` records) and a closed-loop policy rollout (`rollout`, `fwbc rollout`)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from fwbc.control.wbc import WBC, WBCConfig
from fwbc.data.checkpoint import shipped
from fwbc.data.collect import EpisodeSummary
from fwbc.runtime.actors import (
    ENSEMBLE_SEP,
    CheckpointEnsemble,
    DAggerActor,
    DaggerExec,
    HandoverActor,
    LocalPolicy,
    NoiseInjection,
    NoisyOperatorActor,
    OperatorActor,
    PolicyActor,
    ReplayActor,
    hold_action,
    operator_actor,
)
from fwbc.runtime.faults import FaultyEstimator, FaultyPolicy, FaultyRobot, plan_faults
from fwbc.runtime.log import EpisodeLog
from fwbc.runtime.loop import ControlLoop, LoopResult
from fwbc.runtime.observation import CAMERAS, Cameras
from fwbc.runtime.tasks import make_task, sim_config_with, split_task_params
from fwbc.sim.config import SimConfig
from fwbc.sim.robot_sim import SimRobot


def _metrics(task) -> dict:
    return {k: (float(v) if isinstance(v, (int, float, np.floating)) else v) for k, v in task.metrics().items()}


def start_task(
    task_name: str,
    seed: int,
    episode: int = 0,
    variant: str = "",
    config: SimConfig | None = None,
    wbc_config: WBCConfig | None = None,
    task_params=(),
):
    """(task, operator class, sim, wbc, first sample): the sim built for the task and reset.
    `task_params`: `NAME=VALUE` / `NAME=xK` overrides of the task's parameters (`Task.PARAMS`) or of
    the sim's randomisation ranges (`sim.FIELD`)."""
    task_over, sim_over = split_task_params(task_params)
    task, op_cls = make_task(task_name, seed, episode, variant, task_over)
    cfg = sim_config_with(sim_over, config)
    sim = SimRobot(cfg, world_xml=task.world_xml(), equality_xml=task.equality_xml())
    wbc = WBC(wbc_config, figures=cfg.figures)
    s = sim.reset(seed=seed, base_xy_yaw=task.base_start())
    task.setup(sim)
    return task, op_cls, sim, wbc, s


def run_episode(
    task_name: str,
    episode: int,
    seed: int,
    out_dir: Path,
    cameras: bool = True,
    image_px: int = 96,
    variant: str = "",
    config: SimConfig | None = None,
    estimator=None,
    *,
    force: bool = True,
    compensation: str = "support",
    wbc_config: WBCConfig | None = None,
    replay: np.ndarray | None = None,
    replay_ticks: int | None = None,
    log: bool = True,
    task_params=(),
    dagger=None,
    max_seconds: float | None = None,
    noise: NoiseInjection | None = None,
    dagger_exec: DaggerExec | None = None,
) -> EpisodeSummary:
    """One scripted-operator episode, written as `stream/ep_N.parquet` + `frames/ep_N.npz`.
    With an `estimator` its live estimate is logged too (stream `tau_ext_hat`, frames
    `interaction_est`); it never changes what the operator does unless `compensation="on"`.

    The bench variants (docs/tasks.md): `force=False` drops the force intent from the action;
    `compensation` is the demonstrator's `support` (collection), `off`, or the shipped chain (`on`);
    `wbc_config` e.g. the odometry-hold WBC. `replay` (F, 16): execute these actions instead of the
    operator (the same seed reproduces the recorded episode). `dagger`: a policy (checkpoint, shipped
    name or an `infer` callable with a `spec`) drives while the operator labels (`DAggerActor`), executed
    as `dagger_exec` says (default: the checkpoint's chunk length and sampling, measured latency).
    `noise`: DART — the operator's executed command carries this noise, its clean action is recorded
    (`NoisyOperatorActor`)."""
    task, op_cls, sim, wbc, s = start_task(task_name, seed, episode, variant, config, wbc_config, task_params)
    op = op_cls(task, wbc, force=force)  # a recording's scenario sets itself up here (e.g. the payload)
    chain = None
    if compensation in ("on", "gt"):
        from fwbc.compensation.chain import CompensationChain

        chain = CompensationChain.shipped()
        estimator = chain.est if estimator is None else estimator
    stem = f"ep_{episode:06d}"
    out_dir = Path(out_dir)
    log = (
        EpisodeLog(
            out_dir / "stream" / f"{stem}.parquet",
            out_dir / "frames" / f"{stem}.npz",
            episode,
            getattr(task, "payload_kg", 0.0),
        )
        if log
        else None
    )
    cams = Cameras(sim.model, image_px) if cameras else None
    if replay is not None:
        actor = ReplayActor(replay, wbc, replay_ticks)
    elif dagger is not None:
        dx = dagger_exec or DaggerExec()
        infer = (
            make_policy(dagger, seed, noise_scale=dx.noise_scale) if isinstance(dagger, (str, os.PathLike)) else dagger
        )
        if not cameras or infer.spec.image_px != image_px:
            raise ValueError(f"--dagger: the policy reads {infer.spec.image_px} px cameras; collect with --image-px so")
        if estimator is None and infer.spec.force_source == "estimated":
            from fwbc.estimation.hsr_force import HSRForce

            estimator = HSRForce.load(shipped("hsr_force"))
        stroke = sim.cfg.figures.arm.finger_stroke_m
        op.labelling = True
        latency_s = None if dx.latency_ms is None else dx.latency_ms / 1e3
        policy_actor = PolicyActor(
            infer, infer.spec, wbc, stroke, latency_s=latency_s, n_action_steps=dx.n_action_steps
        )
        actor = DAggerActor(policy_actor, OperatorActor(op, sim, wbc))
        actor.reset(hold_action(s, wbc, stroke))
    elif noise is not None and noise.active:
        if getattr(op, "rate", "frame") == "tick":
            raise ValueError(f"--inject-noise: {task_name} is a scripted recording, not a demonstration")
        # it must recover from where the noise put the robot (close on the measured hand, regrasp); a press
        # noise alone leaves the free motion on the operator's own path, and its feel is the recovery
        op.labelling = noise.perturbs_free_motion
        actor = NoisyOperatorActor(op, sim, wbc, noise, [seed, episode, 0xDA27])
    else:
        actor = operator_actor(op, sim, wbc)
    if getattr(op, "rate", "frame") == "tick" and compensation == "support":
        compensation = "off"  # an estimator recording is scripted joint motion, not a demonstration
    loop = ControlLoop(
        sim,
        wbc,
        actor,
        world=sim,
        task=task,
        estimator=estimator,
        chain=chain,
        compensation=compensation,
        cameras=cams,
        frames=True,
        subscribers=[log] if log else [],
    )
    loop.reset(s)
    try:
        res = loop.run(int((task.max_seconds if max_seconds is None else max_seconds) * sim.control_hz))
    finally:
        if cams is not None:
            cams.close()
    return EpisodeSummary(
        episode=episode,
        task=task_name,
        seed=seed,
        success=bool(res.stage == 5),
        stage=res.stage,
        seconds=round(res.n_ticks / sim.control_hz, 3),
        n_ticks=res.n_ticks,
        n_frames=res.n_frames,
        fell=res.fell,
        metrics=_metrics(task),
        stream=str(log.stream_path.relative_to(out_dir)) if log else "",
        frames=str(log.frames_path.relative_to(out_dir)) if log else "",
        stage_times_s=[round(t, 3) for t in res.stage_times_s],
        variant=variant,
        task_values={k: round(v, 6) for k, v in task.values.items()},
        task_params=[_spec(o) for part in split_task_params(task_params) for o in part],
        dagger=str(dagger) if isinstance(dagger, (str, os.PathLike)) else ("policy" if dagger is not None else ""),
    )


def _spec(o) -> str:
    if isinstance(o.value, str):
        return f"{o.name}={o.value}"
    return f"{o.name}=x{o.value:g}" if o.scale else f"{o.name}={o.value:g}"


class BaseTrace:
    """Loop subscriber: the true base position, orientation and velocity of every tick."""

    def on_episode_start(self, loop) -> None:
        self.pos, self.quat, self.vel = [], [], []

    def on_tick(self, d) -> None:
        self.pos.append(d.gt.base_pos_m)
        self.quat.append(d.gt.base_quat_wxyz)
        self.vel.append(d.gt.base_vel_lin_w_ang_b)

    def on_episode_end(self, loop, result) -> None:
        self.pos, self.quat, self.vel = np.array(self.pos), np.array(self.quat), np.array(self.vel)


def drive(
    seconds: float,
    command_at,
    seed: int = 0,
    push_at=None,
    config: SimConfig | None = None,
    wbc_config: WBCConfig | None = None,
):
    """Run the bare robot on scripted WBC commands (and an optional hand push) through the loop;
    returns the true base (position (T, 3), quaternion (T, 4), velocity (T, 6)) at every tick."""
    from fwbc.runtime.actors import ScriptedActor

    sim = SimRobot(config)
    wbc = WBC(wbc_config, figures=sim.cfg.figures)
    s = sim.reset(seed=seed)
    trace = BaseTrace()
    loop = ControlLoop(sim, wbc, ScriptedActor(command_at, sim, push_at), world=sim, subscribers=[trace])
    loop.reset(s)
    loop.run(int(round(seconds * sim.control_hz)))
    return trace.pos, trace.quat, trace.vel


def _latency_summary(queries: list[dict]) -> dict:
    if not queries:
        return {"n": 0}
    lat = np.array([q["latency_s"] for q in queries]) * 1e3
    wall = np.array([q["wall_s"] for q in queries]) * 1e3
    return {
        "n": len(queries),
        "latency_ms_median": round(float(np.median(lat)), 2),
        "latency_ms_max": round(float(lat.max()), 2),
        "wall_ms_median": round(float(np.median(wall)), 2),
        "wall_ms_p95": round(float(np.percentile(wall, 95)), 2),
    }


def make_policy(
    policy: str, seed: int = 0, rtc: bool = False, api_key: str | None = None, noise_scale: float | None = None
):
    """A policy by shipped name (tiny_none, tiny_estimated, tiny_gt), checkpoint folder, the
    ws:// URL of a policy server (`fwbc serve`), or several checkpoints joined by `&` (an ensemble
    whose chunks are averaged, `CheckpointEnsemble`)."""
    if str(policy).startswith(("ws://", "wss://")):
        if rtc:
            raise ValueError("--rtc needs a local policy (the websocket protocol carries no chunk prefix)")
        if noise_scale is not None:
            raise ValueError("--noise-scale needs a local policy (the server applies its checkpoint's setting)")
        from fwbc.runtime.serve import RemotePolicy

        try:
            return RemotePolicy(str(policy), api_key=api_key, seed=seed)
        except OSError as e:  # refused, unreachable, handshake rejected
            raise ValueError(f"{policy}: cannot reach the policy server: {e}") from e
    if ENSEMBLE_SEP in str(policy):
        if rtc:
            raise ValueError("--rtc needs a single checkpoint (each ensemble member would guide its own chunk)")
        members = [p for p in str(policy).split(ENSEMBLE_SEP) if p]
        return CheckpointEnsemble([LocalPolicy(p, seed=seed, noise_scale=noise_scale) for p in members])
    return LocalPolicy(policy, seed=seed, rtc=rtc, noise_scale=noise_scale)


def rollout(
    policy: str | os.PathLike,
    task_name: str,
    seed: int,
    out_dir: str | os.PathLike,
    *,
    compensation: str = "off",
    latency_ms: float | None = None,
    max_seconds: float | None = None,
    n_action_steps: int | None = None,
    temporal_ensemble: float | None = None,
    variant: str = "",
    episode: int = 0,
    config: SimConfig | None = None,
    wbc_config: WBCConfig | None = None,
    infer=None,
    progress: bool = False,
    subscribers=(),
    profile: bool = False,
    rtc: bool = False,
    api_key: str | None = None,
    faults: str = "",
    noise_scale: float | None = None,
    task_params=(),
    estimator_factory=None,
    arm_speed_limit_rps: float | None = None,
    arm_from_pose: str = "never",
    handover_stage: int | None = None,
    handover_state: str | None = None,
) -> dict:
    """One closed-loop episode of a policy on a task. The shipped HSR-Force runs every tick (its
    estimate feeds the policy's estimated force history, the compensation chain when `on`, and the
    log); `estimator_factory(sim)` builds another estimator in its place (e.g. the degraded ground
    truth of the estimate-quality sweep, `fwbc.estimation.degraded`). Returns (and writes to
    OUT/rollout_ep_N.json) the episode's summary."""
    from fwbc.compensation.chain import CompensationChain
    from fwbc.estimation.hsr_force import HSRForce

    if rtc and temporal_ensemble is not None:
        raise ValueError("choose one of RTC and temporal ensembling: both decide how consecutive chunks join")
    infer = infer or make_policy(policy, seed, rtc=rtc, api_key=api_key, noise_scale=noise_scale)
    policy_step = getattr(infer, "checkpoint_step", None)  # read before a fault wrapper hides it
    spec = infer.spec
    task, op_cls, sim, wbc, s = start_task(task_name, seed, episode, variant, config, wbc_config, task_params)
    chain = CompensationChain.shipped() if compensation != "off" else None
    if estimator_factory is not None:
        est = estimator_factory(sim)
    else:
        est = chain.est if chain is not None else HSRForce.load(shipped("hsr_force"))
    seconds = task.max_seconds if max_seconds is None else max_seconds
    robot = sim
    fault_plan = plan_faults(faults, seed, seconds) if faults else []
    if fault_plan:  # sensors, estimator and policy through their faults; the sim itself is untouched
        robot = FaultyRobot(sim, fault_plan)
        s = robot.first(s)
        est = FaultyEstimator(est, fault_plan)
        infer = FaultyPolicy(infer, fault_plan)
    out = Path(out_dir)
    stem = f"ep_{episode:06d}"
    log = EpisodeLog(out / "stream" / f"{stem}.parquet", out / "frames" / f"{stem}.npz", episode)
    cams = Cameras(sim.model, spec.image_px, CAMERAS) if spec.image_px else None
    actor = PolicyActor(
        infer,
        spec,
        wbc,
        sim.cfg.figures.arm.finger_stroke_m,
        latency_s=None if latency_ms is None else latency_ms / 1e3,
        n_action_steps=n_action_steps,
        temporal_ensemble=temporal_ensemble,
        arm_speed_limit_rps=arm_speed_limit_rps,
        arm_from_pose=arm_from_pose,
    )
    handover = handover_stage is not None or bool(handover_state)
    if handover:
        actor = HandoverActor(OperatorActor(op_cls(task, wbc), sim, wbc), actor, handover_stage, handover_state)
    actor.reset(hold_action(s, wbc, sim.cfg.figures.arm.finger_stroke_m))
    loop = ControlLoop(
        robot,
        wbc,
        actor,
        world=sim,
        task=task,
        estimator=est,
        chain=chain,
        compensation=compensation,
        cameras=cams,
        frames=True,
        subscribers=[log, *subscribers],
        stop_at_success=True,
        profile=profile,
    )
    loop.reset(s)
    if handover:
        actor.stage_of = lambda: loop.tracker.completed
    try:
        res: LoopResult = loop.run(int(math.ceil(seconds * sim.control_hz)), progress=progress, desc=task_name)
    finally:
        if cams is not None:
            cams.close()
    summary = {
        "policy": str(policy),
        "policy_step": policy_step,
        "task": task_name,
        "seed": seed,
        "compensation": compensation,
        "rtc": bool(getattr(infer, "rtc", False)),
        "temporal_ensemble": temporal_ensemble,
        "arm_speed_limit_rps": arm_speed_limit_rps,
        "arm_from_pose": arm_from_pose,
        **(
            {"handover_stage": handover_stage, "handover_state": handover_state, "handover_s": actor.handover_s}
            if handover
            else {}
        ),
        "stage": res.stage,
        "stage_names": list(task.stage_names[: res.stage]),
        "stage_times_s": [round(t, 3) for t in res.stage_times_s],
        "success": res.stage == 5,
        "fell": res.fell,
        "sim_s": round(res.sim_s, 3),
        "wall_s": round(res.wall_s, 2),
        "query": _latency_summary(actor.queries),
        "events": len(res.events),
        "faults": [vars(f) for f in fault_plan],
        "metrics": _metrics(task),
        "task_values": {k: round(v, 6) for k, v in task.values.items()},
        "stream": str(log.stream_path),
        "frames": str(log.frames_path),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / f"rollout_{stem}.json").write_text(json.dumps(summary, indent=2))
    if profile:
        summary["timing"] = {k: np.array(v) for k, v in loop.timing.items()}
    return summary


def replay_episode(dataset_dir, episode: int, out_dir) -> dict:
    """Re-execute a collected episode's recorded 15 Hz actions on its seed (`fwbc rollout --replay`),
    with the compensation it was collected with (the demonstrator's support); the sim is
    deterministic, so the stage timeline must come out the same."""
    from fwbc.data.collect import read_manifest

    rows = {r["episode"]: r for r in read_manifest(Path(dataset_dir))}
    if episode not in rows:
        raise ValueError(f"{dataset_dir}: no finished episode {episode} (have {len(rows)})")
    row = rows[episode]
    frames_path = Path(dataset_dir) / row["frames"]
    with np.load(frames_path) as f:
        if "action" not in f:
            raise ValueError(f"{frames_path}: no recorded actions")
        actions = f["action"]
    r = run_episode(
        row["task"],
        episode,
        row["seed"],
        Path(out_dir),
        cameras=False,
        variant=row.get("variant", ""),
        replay=actions,
        replay_ticks=row["n_ticks"],
        task_params=tuple(row.get("task_params", ())),
    )
    recorded = row.get("stage_times_s", [])
    return {
        "task": row["task"],
        "seed": row["seed"],
        "episode": episode,
        "recorded_stage": row["stage"],
        "replayed_stage": r.stage,
        "recorded_stage_times_s": recorded,
        "replayed_stage_times_s": r.stage_times_s,
        "same_stage_timeline": r.stage == row["stage"] and r.stage_times_s == recorded,
        "stream": str(Path(out_dir) / r.stream),
    }
