"""The `fwbc` command: one entry point, subcommands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _record(args: argparse.Namespace) -> int:
    from fwbc.data.stream import read_stream
    from fwbc.sim.recorder import record

    res = record(
        args.scenario,
        args.seconds,
        args.seed,
        args.out,
        push_n=args.push_n,
        payload_kg=args.payload_kg,
        cameras=args.cameras,
        image_px=args.image_px,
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
    from fwbc.data.stream import read_stream
    from fwbc.eval.plots import plot_episode
    from fwbc.sim.recorder import record

    out = Path(args.out)
    res = record("wall", args.seconds, args.seed, out, push_n=args.push_n)
    st = read_stream(res.stream_path)
    _summary(st, res.stream_path, res.fell)
    png = plot_episode(
        st, out / "demo.png", title=f"drive, reach, push the wall with {args.push_n:.0f} N (seed {args.seed})"
    )
    print(f"plot: {png}")
    return 1 if res.fell else 0


def _collect(args: argparse.Namespace) -> int:
    from fwbc.data.collect import collect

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
    )
    ok = sum(r["success"] for r in rows)
    print(f"{args.out}: {len(rows)} episodes, {ok} reached all five stages")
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


def build_parser() -> argparse.ArgumentParser:
    from fwbc.sim.scenarios import SCENARIOS

    p = argparse.ArgumentParser(prog="fwbc", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("demo", help="scripted episode: drive, reach, push against a wall; stream + plot")
    d.add_argument("--out", default="fwbc_out")
    d.add_argument("--seconds", type=float, default=14.0)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--push-n", type=float, default=40.0)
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
    r.set_defaults(func=_record)

    from fwbc.data.collect import TASKS

    c = sub.add_parser("collect", help="scripted-teleoperation episodes -> WL&Arm-Sim dataset (200 Hz + LeRobot 15 Hz)")
    c.add_argument("--task", choices=TASKS)
    c.add_argument("--mix", choices=["paper"], help="the paper's composition over --episodes")
    c.add_argument("--episodes", type=int, default=1)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", required=True)
    c.add_argument("--resume", action="store_true", help="continue an interrupted collection in --out")
    c.add_argument("--no-cameras", action="store_true")
    c.add_argument("--image-px", type=int, default=96)
    c.add_argument("--variant", default="", help="task variant, e.g. wipe stains: id, ood, eval (1:2)")
    c.add_argument("--no-lerobot", action="store_true", help="skip the LeRobotDataset export")
    c.set_defaults(func=_collect)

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
    except ValueError as e:  # bad input: a clear message, no traceback
        print(f"fwbc: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
