"""The `fwbc` command: one entry point, subcommands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from fwbc.data.checkpoint import shipped
from fwbc.sim.config import PROFILES

TE_HELP = "ACT's temporal ensembling with decay M (a chunk every frame; ACT uses 0.01)"
ARM_SPEED_HELP = "cap each executed arm joint target's speed at RAD_S (a chunk switch becomes a ramp)"
ARM_FROM_POSE_MODES = ("never", "until_held", "always")  # as fwbc.runtime.actors' (a test checks it)
ARM_FROM_POSE_HELP = (
    "arm joint targets from the chunk's E pose through the WBC's IK: always, or until_held (while the "
    "gripper has not held anything: reach from the pose, contact from the joint targets); default never"
)
HANDOVER_HELP = "the scripted operator drives until K stages are done, then the policy (a sub-skill evaluation)"
HANDOVER_STATE_HELP = (
    "and until the operator enters this state of its own, e.g. wiping's wipe (its first stroke on the board)"
)


def _record(args: argparse.Namespace) -> int:
    from fwbc.data.stream import read_stream
    from fwbc.runtime.record import record
    from fwbc.sim.config import sim_profile

    res = record(
        args.scenario,
        args.seconds,
        args.seed,
        args.out,
        push_n=args.push_n,
        payload_kg=args.payload_kg,
        cameras=args.cameras,
        image_px=args.image_px,
        compensation=args.compensation,
        config=sim_profile(args.sim_profile),
    )
    st = read_stream(res.stream_path)
    _summary(st, res.stream_path, res.fell)
    return 1 if res.fell else 0


def _summary(st: dict, path: Path, fell: bool) -> None:
    pos = st["gt_base_pos"]
    f = np.linalg.norm(st["gt_wrench_ee"][:, :3], axis=1)
    print(f"wrote {path} ({len(st['t_s'])} ticks at 200 Hz, {st['t_s'][-1]:.2f} s)")
    print(
        f"  base travel {np.linalg.norm(pos[-1, :2] - pos[0, :2]):.3f} m, height {pos[:, 2].min():.3f}–"
        f"{pos[:, 2].max():.3f} m, max |f_E| {f.max():.1f} N, contact ticks {int(np.sum(st['gt_contact']))}"
        f"{', FELL' if fell else ''}"
    )


def _demo(args: argparse.Namespace) -> int:
    from fwbc.runtime.demo import demo

    rows = demo(args.out, policy=args.policy, max_seconds=args.max_seconds, progress=not args.quiet)
    print(f"summary: {Path(args.out) / 'demo.json'}")
    return 0 if rows else 1


def _collect(args: argparse.Namespace) -> int:
    from fwbc.runtime.actors import DaggerExec
    from fwbc.runtime.collect import collect

    if (args.task is None) == (args.mix is None):
        raise ValueError("give exactly one of --task or --mix")
    rows = collect(
        args.out,
        task=args.task,
        mix=args.mix,
        episodes=args.episodes,
        seed=args.seed,
        resume=args.resume,
        cameras=not args.no_cameras,
        image_px=args.image_px,
        variant=args.variant,
        export=not args.no_lerobot,
        workers=args.workers,
        task_params=_task_params(args),
        dagger=args.dagger,
        ray_address=args.ray,
        max_seconds=args.max_seconds,
        inject_noise=args.inject_noise,
        dagger_exec=DaggerExec(args.n_action_steps, args.noise_scale, args.latency_ms),
    )
    ok = sum(r["success"] for r in rows)
    print(f"{args.out}: {len(rows)} episodes, {ok} reached all five stages")
    return 0


def _rollout_variant(args: argparse.Namespace) -> str:
    """--variant, or the bench's for the seed (its wiping stain family), so that `fwbc rollout --seed S`
    replays trial S of `fwbc bench success` (same policy settings) rather than another world."""
    if args.variant is not None:
        return args.variant
    from fwbc.eval.success_bench import stain_family

    return stain_family(args.seed) if args.task == "wipe" else ""


def _rollout(args: argparse.Namespace) -> int:
    import json

    from fwbc.runtime.episode import rollout

    if args.replay:
        return _replay(args)
    missing = [f"--{k}" for k in ("policy", "task", "seed") if getattr(args, k) is None]
    if missing:
        raise ValueError(f"rollout needs {', '.join(missing)} (or --replay DIR --episode N)")
    res = rollout(
        args.policy,
        args.task,
        args.seed,
        args.out,
        compensation=args.compensation,
        latency_ms=args.latency_ms,
        max_seconds=args.max_seconds,
        n_action_steps=args.n_action_steps,
        variant=_rollout_variant(args),
        progress=not args.quiet,
        rtc=args.rtc,
        temporal_ensemble=args.temporal_ensemble,
        arm_speed_limit_rps=args.arm_speed_limit,
        arm_from_pose=args.arm_from_pose,
        api_key=_read_api_key(args.api_key_file),
        faults=args.fault,
        noise_scale=args.noise_scale,
        task_params=_task_params(args),
        handover_stage=args.handover_stage,
        handover_state=args.handover_state,
    )
    keys = (
        "task",
        "seed",
        "stage",
        "stage_times_s",
        "fell",
        "sim_s",
        "wall_s",
        "query",
        "compensation",
        "policy",
        "faults",
        "task_values",
    )
    print(json.dumps({k: res[k] for k in keys}))
    return 0


def _bench_operator(args: argparse.Namespace) -> int:
    from fwbc.eval.operator_bench import parse_seeds, run_bench, table

    rows = run_bench(
        args.variants.split(","),
        args.tasks.split(","),
        parse_seeds(args.seeds),
        args.json,
        progress=not args.quiet,
        task_params=_task_params(args),
    )
    print(table(rows))
    return 0


def _bench_sweep(args: argparse.Namespace) -> int:
    from fwbc.eval.operator_bench import parse_seeds, run_sweep

    run_sweep(
        args.variant,
        args.task,
        args.param,
        args.values.split(","),
        parse_seeds(args.seeds),
        args.json,
        not args.quiet,
        task_params=_task_params(args),
    )
    print(Path(args.json).with_suffix(".md").read_text())
    return 0


def _task_params(args: argparse.Namespace) -> tuple[str, ...]:
    """--task-param specs, with --sim-profile as `sim.profile=NAME` (so it is recorded with them)."""
    extra = (f"sim.profile={args.sim_profile}",) if getattr(args, "sim_profile", None) else ()
    return (*args.task_param, *extra)


def _task_param_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--task-param",
        action="append",
        default=[],
        metavar="NAME=VALUE|NAME=xK",
        help=(
            "fix or rescale a task parameter, a sim randomisation range (sim.FIELD) or a sensor setting "
            "(sim.sensors.FIELD, sim.motor.FIELD); docs/tasks.md; repeatable"
        ),
    )
    p.add_argument(
        "--sim-profile",
        default=None,
        choices=list(PROFILES),
        help="the robot sim's profile (docs/sim.md): default, or hard (a robot as unkind as a real one)",
    )


def _bench_success(args: argparse.Namespace) -> int:
    from fwbc.eval.operator_bench import parse_seeds
    from fwbc.eval.success_bench import run_bench

    seeds = parse_seeds(args.seeds) if args.seeds else list(range(args.first_seed, args.first_seed + args.trials))
    if (Path(args.out) / "trials.jsonl").exists() and not args.resume:
        raise ValueError(f"{args.out} already holds trials: pass --resume to continue, or a new --out")
    policies = dict(kv.split("=", 1) for kv in args.policies.split(",") if kv) if args.policies else None
    if policies:  # RUN_A+RUN_B: training-run replicates of one force source
        policies = {f: (v.split("+") if "+" in v else v) for f, v in policies.items()}
    run_bench(
        args.variants.split(","),
        args.tasks.split(","),
        seeds,
        args.out,
        policies=policies,
        workers=args.workers,
        ray_address=args.ray,
        videos=not args.no_videos,
        max_seconds=args.max_seconds,
        task_params=_task_params(args),
        inference={
            "n_action_steps": args.n_action_steps,
            "noise_scale": args.noise_scale,
            "rtc": args.rtc or None,
            "temporal_ensemble": args.temporal_ensemble,
            "latency_ms": args.latency_ms,
            "arm_speed_limit_rps": args.arm_speed_limit,
            "arm_from_pose": args.arm_from_pose,
            "handover_stage": args.handover_stage,
            "handover_state": args.handover_state,
        },
        progress=not args.quiet,
    )
    print((Path(args.out) / "table.md").read_text())
    return 0


def _replay(args: argparse.Namespace) -> int:
    import json

    from fwbc.runtime.episode import replay_episode

    res = replay_episode(args.replay, args.episode, args.out)
    print(json.dumps(res))
    return 0 if res["same_stage_timeline"] else 1


def _read_api_key(path: str | None) -> str | None:
    if not path:
        return None
    key = Path(path).read_text().strip()
    if not key:
        raise ValueError(f"{path}: the API key file is empty")
    return key


def _serve(args: argparse.Namespace) -> int:
    import logging

    from fwbc.runtime.actors import LocalPolicy
    from fwbc.runtime.serve import PolicyServer, ServeConfig

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    cfg = ServeConfig(host=args.host, port=args.port, api_key=_read_api_key(args.api_key_file))
    server = PolicyServer(LocalPolicy(args.policy, seed=args.seed), cfg)
    print(f"serving {args.policy} on ws://{args.host}:{args.port} (GET /healthz; Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        server.stop()
    return 0


def _data_info(args: argparse.Namespace) -> int:
    import json

    from fwbc.data.collect import dataset_info

    info = dataset_info(args.dir)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{args.dir}: {info['episodes']} episodes, {info['hours']:.3f} h, LeRobot export: {info['lerobot']}")
    print(f"{'task':<16}{'share':>7}{'episodes':>10}{'hours':>8}{'success':>9}  stage reached 0..5")
    for name, t in info["tasks"].items():
        print(
            f"{name:<16}{info['composition'][name]:>7.1%}{t['episodes']:>10}{t['seconds'] / 3600:>8.3f}"
            f"{t['success'] / t['episodes']:>9.0%}  {t['stage_reached']}"
        )
    return 0


def _estimator_train(args: argparse.Namespace) -> int:
    from fwbc.estimation.pipeline import train_all

    seeds = tuple(int(x) for x in args.seeds.split(","))
    out = train_all(
        args.data,
        args.out,
        seeds=seeds,
        heldout=args.heldout,
        steps_scale=args.steps_scale,
        extra_train=args.extra_train,
        mask_after_ticks=args.mask_after_ticks,
    )
    print(f"checkpoints in {out}")
    return 0


def _estimator_eval(args: argparse.Namespace) -> int:
    import json

    from fwbc.data.stream import read_stream
    from fwbc.estimation.hsr_force import HSRForce
    from fwbc.estimation.metrics import latex_table, markdown_table
    from fwbc.estimation.pipeline import evaluate
    from fwbc.eval.plots import plot_door_estimate

    res = evaluate(
        args.data,
        args.checkpoints,
        heldout=args.heldout,
        payload_kg=args.payload_kg,
        known_load_dir=args.known_load,
        test_dir=args.test,
        bootstrap=args.bootstrap,
    )
    md = markdown_table(res["table"], res["intervals_95"])
    print(md)
    print(f"{res['split']} episodes: {res['heldout']}, seeds {res['seeds']}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "estimator_table.md").write_text(md + "\n")
    (out / "estimator_table.tex").write_text(latex_table(res["table"], res["intervals_95"]) + "\n")
    json_path = Path(args.json) if args.json else out / "estimator_table.json"
    json_path.write_text(json.dumps(res, indent=2))
    if res["door_episode"]:
        est = HSRForce.load(Path(args.checkpoints) / "hsr_force" / f"seed{res['seeds'][0]}")
        st = read_stream(res["door_episode"])
        print(f"plot: {plot_door_estimate(st, est.run(st), out / 'door_estimate.png')}")
    return 0


def _estimator_run(args: argparse.Namespace) -> int:
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    from fwbc.data.stream import read_stream
    from fwbc.estimation.replay import estimate_stream

    cols = estimate_stream(read_stream(args.stream), args.estimator, args.checkpoint)
    table = {k: pa.array(v) for k, v in cols.items() if np.ndim(v) == 1}
    for k, v in cols.items():
        if np.ndim(v) == 2:
            table[k] = pa.FixedSizeListArray.from_arrays(pa.array(np.asarray(v, float).ravel()), v.shape[1])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(table), args.out)
    print(
        f"wrote {args.out}: {len(cols['t_s'])} ticks, {int(cols['valid'].sum())} valid, "
        f"median |f| {np.nanmedian(cols['force_hat_n']):.2f} N"
    )
    return 0


def _compensation_train(args: argparse.Namespace) -> int:
    import json

    from fwbc.compensation.generator import GeneratorConfig
    from fwbc.compensation.training import train_and_eval
    from fwbc.estimation.hsr_force import HSRForce

    est = HSRForce.load(args.estimator or shipped("hsr_force"))
    res = train_and_eval(args.data, est, args.out, load=args.load, cfg=GeneratorConfig(seed=args.seed))
    print(json.dumps(res, indent=2))
    print(f"generator checkpoint: {args.out}")
    if args.json:
        from fwbc.eval.report import write_figures

        write_figures(args.json, res)
    return 0


def _quiet_lerobot_imports() -> None:
    import logging

    # LeRobot probes torchcodec (video decoding) at import and logs a long traceback when FFmpeg is
    # absent; our datasets store PNG frames, so the video decoder is never needed.
    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)


def _policy_train(args: argparse.Namespace) -> int:
    _quiet_lerobot_imports()
    from fwbc.policy.train import TrainArgs, train

    last = train(
        TrainArgs(
            data=args.data,
            out=args.out,
            preset=args.preset,
            force=args.force,
            steps=args.steps,
            batch=args.batch,
            seed=args.seed,
            save_every=args.save_every,
            resume=args.resume,
            estimator=args.estimator,
            pretrained=args.pretrained,
            tokenizer=args.tokenizer,
            gradient_checkpointing=args.gradient_checkpointing,
            num_workers=args.workers,
            ema_decay=args.ema_decay,
            in_memory=args.in_memory,
            augment=args.augment,
            model_image_px=args.model_image_px,
            relative_arm=args.relative_arm,
            state_drop=tuple(n for n in args.state_drop.split(",") if n),
            memory=tuple(n for n in args.memory.split(",") if n),
            extra_data=tuple(args.extra_data),
            tasks=tuple(t for t in args.tasks.split(",") if t),
        )
    )
    print(f"checkpoint: {last}")
    return 0


def _policy_eval(args: argparse.Namespace) -> int:
    import json

    _quiet_lerobot_imports()
    from fwbc.policy.evaluate import discover_runs, eval_offline, table_markdown

    results = [
        eval_offline(r, args.data, stride=args.stride, seed=args.seed, estimator=args.estimator)
        for r in discover_runs(args.runs)
    ]
    print(table_markdown(results))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from fwbc.sim.scenarios import SCENARIOS

    p = argparse.ArgumentParser(prog="fwbc", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("demo", help="the FWBC policy in closed loop on a door and a wiping episode: video, plots")
    d.add_argument("--out", default="fwbc_out")
    d.add_argument("--policy", default="tiny_estimated", help="the FWBC policy (force tokens from HSR-Force)")
    d.add_argument("--max-seconds", type=float, default=None, help="episode length cap (default: the task's limit)")
    d.add_argument("--quiet", action="store_true")
    d.set_defaults(func=_demo)

    sim = sub.add_parser("sim", help="simulation tools").add_subparsers(dest="sim_cmd", required=True)
    r = sim.add_parser("record", help="record a scenario's 200 Hz stream as parquet")
    r.add_argument("--scenario", required=True, choices=SCENARIOS)
    r.add_argument("--seconds", type=float, default=10.0)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default="fwbc_out")
    r.add_argument("--push-n", type=float, default=50.0, help="push force at E for --scenario push (N)")
    r.add_argument("--payload-kg", type=float, default=0.72, help="payload mass for --scenario payload (kg)")
    r.add_argument("--cameras", action="store_true", help="also render base/hand/third cameras at 15 Hz")
    r.add_argument("--image-px", type=int, default=96)
    r.add_argument(
        "--compensation",
        default="off",
        choices=["off", "on", "gt"],
        help="whole-body compensation chain in the loop (on: HSR-Force estimates; gt: true load)",
    )
    r.add_argument(
        "--sim-profile", default="default", choices=list(PROFILES), help="the robot sim's profile (docs/sim.md)"
    )
    r.set_defaults(func=_record)

    from fwbc.runtime.tasks import TASKS

    c = sub.add_parser("collect", help="scripted-teleoperation episodes -> WL&Arm-Sim dataset (200 Hz + LeRobot 15 Hz)")
    c.add_argument("--task", choices=TASKS)
    c.add_argument(
        "--mix",
        choices=["paper", "force"],
        help="paper: the paper's composition; force: door, door without closer, wiping (the stage-success tasks)",
    )
    c.add_argument("--episodes", type=int, default=1)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", required=True)
    c.add_argument("--resume", action="store_true", help="continue an interrupted collection in --out")
    c.add_argument("--no-cameras", action="store_true")
    c.add_argument("--image-px", type=int, default=96)
    c.add_argument("--variant", default="", help="task variant, e.g. wipe stains: id, ood, eval (1:2)")
    c.add_argument("--no-lerobot", action="store_true", help="skip the LeRobotDataset export")
    c.add_argument("--workers", type=int, default=1, help="episodes in parallel processes (one core each)")
    c.add_argument("--ray", default=None, help="episodes as Ray tasks: a cluster address (shared OUT), or 'local'")
    c.add_argument(
        "--dagger",
        default=None,
        help="a policy drives while the operator labels each frame (DAgger data; docs/policy.md)",
    )
    c.add_argument("--n-action-steps", type=int, default=None, help="--dagger: actions executed per chunk")
    c.add_argument(
        "--noise-scale", type=float, default=None, help="--dagger: flow-matching noise scale, 0 = deterministic"
    )
    c.add_argument("--latency-ms", type=float, default=None, help="--dagger: inference latency in sim time")
    c.add_argument("--max-seconds", type=float, default=None, help="cap each episode below its task's time limit")
    c.add_argument(
        "--inject-noise",
        default="",
        metavar="SPEC",
        help="DART demonstrations: noise on the operator's executed command, its clean action recorded, "
        "e.g. arm=0.04,base=0.05,yaw=0.1[,tau=0.5,block=1,duty=0.5,close=P,press=N] (close: early gripper "
        "closes; press: s.d. in N of an extra force intent while the operator presses; docs/policy.md)",
    )
    _task_param_arg(c)
    c.set_defaults(func=_collect)

    ro = sub.add_parser("rollout", help="one closed-loop episode of a policy on a task; prints one JSON line")
    ro.add_argument("--policy", help="shipped name (tiny_none, …), checkpoint folder, or ws://HOST:PORT")
    ro.add_argument("--task", choices=["door", "door_no_closer", "wipe", "pick_place"])
    ro.add_argument("--seed", type=int)
    ro.add_argument(
        "--replay", default=None, help="a `fwbc collect` folder: replay --episode's recorded actions (same seed)"
    )
    ro.add_argument("--episode", type=int, default=0, help="with --replay: the episode index")
    ro.add_argument("--out", required=True)
    ro.add_argument("--compensation", default="off", choices=["off", "on", "gt"])
    ro.add_argument("--latency-ms", type=float, default=None, help="inference latency in sim time (default: measured)")
    ro.add_argument("--max-seconds", type=float, default=None, help="default: the task's time limit")
    ro.add_argument("--n-action-steps", type=int, default=None, help="actions executed per chunk (default: config)")
    ro.add_argument(
        "--variant",
        default=None,
        help="task variant, e.g. wipe stains: id, ood (default: the one `fwbc bench success` gives the seed,"
        " so a rollout repeats that bench trial; wipe: id when seed %% 3 == 0, else ood)",
    )
    ro.add_argument("--rtc", action="store_true", help="real-time chunking (LeRobot's RTC guidance)")
    ro.add_argument("--temporal-ensemble", type=float, default=None, metavar="M", help=TE_HELP)
    ro.add_argument("--arm-speed-limit", type=float, default=None, metavar="RAD_S", help=ARM_SPEED_HELP)
    ro.add_argument("--arm-from-pose", default="never", choices=ARM_FROM_POSE_MODES, help=ARM_FROM_POSE_HELP)
    ro.add_argument("--handover-stage", type=int, default=None, metavar="K", help=HANDOVER_HELP)
    ro.add_argument("--handover-state", default=None, metavar="STATE", help=HANDOVER_STATE_HELP)
    ro.add_argument("--api-key-file", default=None, help="API key for a ws:// policy server")
    ro.add_argument("--fault", default="", help="inject faults, e.g. torque_dropout,policy_stall_200 (docs/runtime.md)")
    ro.add_argument(
        "--noise-scale", type=float, default=None, help="flow-matching noise scale, 0 = deterministic (default: ckpt)"
    )
    _task_param_arg(ro)
    ro.add_argument("--quiet", action="store_true", help="no progress bar")
    ro.set_defaults(func=_rollout)

    b = sub.add_parser("bench", help="benchmarks with their own CLI").add_subparsers(dest="bench_cmd", required=True)
    bo = b.add_parser("operator", help="the scripted operator's variants: do the tasks need force and support?")
    bo.add_argument("--variants", default="full,no_force,no_support,bc,hold")
    bo.add_argument("--tasks", default="door,door_no_closer,wipe,wipe_ood")
    bo.add_argument("--seeds", default="20000-20049", help="A-B (inclusive) or a,b,c")
    bo.add_argument("--json", required=True, help="records out (a .jsonl beside it makes the run resumable)")
    _task_param_arg(bo)
    bo.add_argument("--quiet", action="store_true")
    bo.set_defaults(func=_bench_operator)

    bw = b.add_parser("sweep", help="operator success against one task parameter (robustness sweep)")
    bw.add_argument("--task", default="door", help="a bench task (door, door_no_closer, wipe, wipe_ood, pick_place)")
    bw.add_argument("--variant", default="full", help="an operator variant (full, no_force, no_support, bc, hold)")
    bw.add_argument("--param", required=True, help="a task parameter (docs/tasks.md) or sim.FIELD")
    bw.add_argument("--values", required=True, help="comma-separated VALUE or xSCALE, e.g. x0.5,x1,x2")
    bw.add_argument("--seeds", default="30000-30004", help="A-B (inclusive) or a,b,c; the same at every value")
    bw.add_argument("--json", required=True, help="records out (+ .md table, .png plot, .jsonl to resume)")
    bw.add_argument("--quiet", action="store_true")
    _task_param_arg(bw)
    bw.set_defaults(func=_bench_sweep)

    bs = b.add_parser("success", help="closed-loop stage success of the policy variants (the paper's tables)")
    bs.add_argument("--variants", default="pi05,fi,fwbc,fwbc_gt,pi05_hold")
    bs.add_argument("--tasks", default="door,door_no_closer,wipe")
    bs.add_argument("--trials", type=int, default=25, help="seeds per task: --first-seed … +trials-1")
    bs.add_argument("--first-seed", type=int, default=50000, help="fresh seeds, never used for training or tuning")
    bs.add_argument("--seeds", default=None, help="explicit seeds instead: A-B (inclusive) or a,b,c")
    bs.add_argument(
        "--policies",
        default=None,
        help="checkpoints by force source, e.g. none=RUN_A,estimated=RUN_B,gt=RUN_C; "
        "RUN_B1+RUN_B2: training-run replicates (three consecutive trial seeds per run, in turn)",
    )
    bs.add_argument("--workers", type=int, default=1, help="parallel trial processes (one core each)")
    bs.add_argument("--ray", default=None, help="run trials as Ray tasks: a cluster address, or 'local'")
    bs.add_argument("--out", required=True)
    bs.add_argument("--resume", action="store_true", help="continue the trials already in OUT/trials.jsonl")
    bs.add_argument("--no-videos", action="store_true")
    bs.add_argument("--max-seconds", type=float, default=None, help="shorter time limit (smoke runs; policy rows)")
    bs.add_argument("--n-action-steps", type=int, default=None, help="actions executed per chunk, every policy row")
    bs.add_argument("--noise-scale", type=float, default=None, help="flow-matching noise scale (0 = deterministic)")
    bs.add_argument("--rtc", action="store_true", help="real-time chunking for every policy row")
    bs.add_argument("--temporal-ensemble", type=float, default=None, metavar="M", help=TE_HELP + ", every policy row")
    bs.add_argument(
        "--arm-speed-limit", type=float, default=None, metavar="RAD_S", help=ARM_SPEED_HELP + ", every policy row"
    )
    bs.add_argument(
        "--arm-from-pose", default=None, choices=ARM_FROM_POSE_MODES, help=ARM_FROM_POSE_HELP + ", every policy row"
    )
    bs.add_argument("--handover-stage", type=int, default=None, metavar="K", help=HANDOVER_HELP + ", every policy row")
    bs.add_argument("--handover-state", default=None, metavar="STATE", help=HANDOVER_STATE_HELP)
    bs.add_argument(
        "--latency-ms",
        type=float,
        default=None,
        help="fixed inference latency in sim time, every policy row (default: each query's measured wall time)",
    )
    _task_param_arg(bs)
    bs.add_argument("--quiet", action="store_true")
    bs.set_defaults(func=_bench_success)

    sv = sub.add_parser("serve", help="serve a policy over openpi's websocket protocol (docs/serving.md)")
    sv.add_argument("--policy", required=True, help="shipped name or checkpoint folder")
    sv.add_argument("--host", default="127.0.0.1", help="bind address (loopback unless you say otherwise)")
    sv.add_argument("--port", type=int, default=8000)
    sv.add_argument("--api-key-file", default=None, help="require `Authorization: Api-Key <key>` (key in this file)")
    sv.add_argument("--seed", type=int, default=0, help="flow-matching noise seed when a request sends none")
    sv.set_defaults(func=_serve)

    est = sub.add_parser("estimator", help="HSR-Force and baselines").add_subparsers(dest="est_cmd", required=True)
    t = est.add_parser("train", help="train HSR-Force, NEXT, DF-MLP (each seed) and identify GMO-SI")
    t.add_argument("--data", required=True, help="folder of `fwbc collect` outputs (excite, calib, touch, door)")
    t.add_argument("--out", required=True)
    t.add_argument("--seeds", default="0,1,2")
    t.add_argument("--heldout", type=int, default=25, help="episodes per kind held out for evaluation")
    t.add_argument("--steps-scale", type=float, default=1.0, help="scale every method's training steps")
    t.add_argument("--extra-train", nargs="*", default=None, help="more `fwbc collect` folders, training split only")
    t.add_argument(
        "--mask-after-ticks",
        type=int,
        default=None,
        help="HSR-Force: free ticks after a labelled contact the experts' loss skips "
        "(default 3: covers up to 2 ticks of sensing latency; docs/estimation.md)",
    )
    t.set_defaults(func=_estimator_train)
    e = est.add_parser("eval", help="the paper's estimator table on the validation or the test episodes")
    e.add_argument("--data", required=True, help="the training folder: its held-out episodes are the validation split")
    e.add_argument("--checkpoints", required=True)
    e.add_argument("--heldout", type=int, default=25)
    e.add_argument("--test", default=None, help="a folder of fresh-seed recordings: the table on all of them instead")
    e.add_argument("--bootstrap", type=int, default=200, help="episode resamples for the 95 %% intervals (0: none)")
    e.add_argument("--payload-kg", type=float, nargs="*", default=None, help="restrict known-load metrics")
    e.add_argument(
        "--known-load", default=None, help="folder of calibration recordings to use for the known-load columns instead"
    )
    e.add_argument("--json", default=None)
    e.add_argument("--out", default="fwbc_out/estimator")
    e.set_defaults(func=_estimator_eval)
    r = est.add_parser("run", help="apply an estimator to a recorded 200 Hz stream")
    r.add_argument("--stream", required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--checkpoint", default=None, help="default: the shipped HSR-Force")
    r.add_argument("--estimator", default="hsr_force", choices=["hsr_force", "gmo_si", "next", "gt_sensor"])
    r.set_defaults(func=_estimator_run)

    comp = sub.add_parser("compensation", help="whole-body compensation generator").add_subparsers(
        dest="comp_cmd", required=True
    )
    ct = comp.add_parser("train", help="train C_psi on demonstrations; prints held-out L1 vs zero and linear")
    ct.add_argument("--data", nargs="+", required=True, help="`fwbc collect` folders (door, wipe, …)")
    ct.add_argument("--out", required=True)
    ct.add_argument("--estimator", default=None, help="HSR-Force checkpoint (default: the shipped one)")
    ct.add_argument("--load", default="estimated", choices=["estimated", "gt"])
    ct.add_argument("--seed", type=int, default=0)
    ct.add_argument("--json", default=None, help="write the held-out figures here too (docs/compensation/…)")
    ct.set_defaults(func=_compensation_train)

    pol = sub.add_parser("policy", help="the force-conditioned pi0.5 (pi05_force)").add_subparsers(
        dest="policy_cmd", required=True
    )
    pt = pol.add_parser("train", help="fine-tune pi05_force on a collected dataset (checkpoint/resume)")
    pt.add_argument("--data", required=True, help="a `fwbc collect` folder with its LeRobot export")
    pt.add_argument("--out", required=True)
    pt.add_argument("--preset", default="tiny", choices=["tiny", "small", "pi05"])
    pt.add_argument("--force", default="estimated", choices=["none", "estimated", "gt"])
    pt.add_argument("--steps", type=int, default=1500)
    pt.add_argument("--batch", type=int, default=16)
    pt.add_argument("--seed", type=int, default=0)
    pt.add_argument("--save-every", type=int, default=250)
    pt.add_argument("--resume", action="store_true", help="continue OUT/last")
    pt.add_argument("--estimator", default=None, help="HSR-Force checkpoint for --force estimated (default: shipped)")
    pt.add_argument("--pretrained", default=None, help="π0.5 / pi05_force weights to start from (strict)")
    pt.add_argument("--workers", type=int, default=0, help="data-loader worker processes")
    pt.add_argument(
        "--state-drop",
        default="",
        help="observation.state names hidden from the policy, e.g. base_nom_prev_vx,base_nom_prev_vy,base_nom_prev_wz",
    )
    pt.add_argument(
        "--memory",
        default="",
        help="memory features appended to the state, comma-separated: gripper_held (has the gripper held something "
        "this episode), gripper_held_age (how long ago it latched, full at 10 s), "
        "gripper_held_age60 (the same, full at 60 s), held_base_dx / held_base_dy (the base's displacement since "
        "the latch, dead-reckoned from the nominal base commands)",
    )
    pt.add_argument("--extra-data", nargs="*", default=[], help="more collect folders (DAgger rounds), same split rule")
    pt.add_argument(
        "--tasks", default="", help="comma-separated: train on these tasks' episodes only, e.g. door (default: all)"
    )
    pt.add_argument("--in-memory", action="store_true", help="frames served from memory (CPU presets; same items)")
    pt.add_argument("--ema-decay", type=float, default=0.0, help="> 0: ship the weights' moving average (e.g. 0.999)")
    pt.add_argument(
        "--augment",
        default="",
        help="training image augmentation, e.g. shift=4,brightness=0.2,contrast=0.2 (fwbc.policy.augment)",
    )
    pt.add_argument(
        "--model-image-px",
        type=int,
        default=None,
        help="tiny / small: the size π0.5 resizes camera images to (default 48; a multiple of the 8 px patch)",
    )
    pt.add_argument(
        "--relative-arm",
        action="store_true",
        help="arm joint targets relative to the measured joints (π0.5's relative actions; docs/policy.md)",
    )
    pt.add_argument("--tokenizer", default=None, help="tokenizer name or local folder (pi05 preset: PaliGemma's)")
    pt.add_argument("--gradient-checkpointing", action="store_true", help="recompute activations (pi05 on one GPU)")
    pt.set_defaults(func=_policy_train)
    pe = pol.add_parser("eval-offline", help="held-out flow-matching loss and action error per group")
    pe.add_argument("--runs", required=True, help="a checkpoint, or a folder of runs (e.g. none/ estimated/ gt/)")
    pe.add_argument("--data", required=True)
    pe.add_argument("--stride", type=int, default=3, help="evaluate every n-th held-out frame")
    pe.add_argument("--seed", type=int, default=0)
    pe.add_argument("--json", default=None)
    pe.add_argument("--estimator", default=None, help="HSR-Force checkpoint for estimated runs (default: shipped)")
    pe.set_defaults(func=_policy_eval)

    data = sub.add_parser("data", help="dataset tools").add_subparsers(dest="data_cmd", required=True)
    i = data.add_parser("info", help="episodes, hours, composition and stage success of a dataset folder")
    i.add_argument("dir")
    i.add_argument("--json", action="store_true")
    i.set_defaults(func=_data_info)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, FileExistsError) as e:  # bad input: a clear message, no traceback
        print(f"fwbc: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
