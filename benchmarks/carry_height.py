"""Where does the stain decide the wiping carry? The hand's height and the base's stop, against the stain.

The scripted operator plans from the stain's bounding boxes (privileged: `Wipe.stain_boxes`): by
default it carries the eraser at the first region's mid height and stops its base before the region's
centre, so both are decided during the drive, when the stain is barely in view; with
`--task-param press_at_centre=1 --task-param carry_at_centre=1` neither depends on the stain and the
arm moves to it at the board. For every wiping episode of a collected folder (`fwbc collect`) or a
rollout folder (`fwbc rollout`), this reads the stream and reports:
- carry height: the hand's world z (FK of the measured joints placed by the true base pose), median
  over the drive to the board (after the pick: stage 2, base past 0.4 m along x and moving faster than
  0.1 m/s, before the eraser first touches the board: true force at E below −5 N along world x with
  E within 8 cm of the board's face);
- base stop: the base's world y when the eraser first touches the board;
- the first stain region's mid height and centre y;
and per source, over its episodes (≥ 3): the standard deviations and the correlations of carry height
with the region's height and of the base stop with its y (1: the stain decides it during the drive).
Run: python benchmarks/carry_height.py FOLDER|ROLLOUT_DIR [...] [--json OUT]"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fwbc.control.wbc import WBC
from fwbc.data.collect import list_episodes
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.tasks import make_task

DRIVE_FROM_X_M = 0.4  # past the side table: the drive to the board
DRIVE_SPEED_MPS = 0.1
TOUCH_N = 5.0
NEAR_BOARD_M = 0.08  # E within this of the board's face
WIPING_STAGE = 2  # Approach and Pick done


def episodes(source: str) -> list[tuple[Path, int, str]]:
    """(stream, seed, stain family) of every wiping episode of a collect folder or a rollout folder."""
    ro = Path(source) / "rollout_ep_000000.json"
    if ro.exists():
        meta = json.loads(ro.read_text())
        return [(Path(meta["stream"]), int(meta["seed"]), meta["metrics"]["stain_family"])]
    rows = [(p, r) for p, r in list_episodes(source) if r["task"] == "wipe"]
    if not rows:
        raise SystemExit(f"{source}: neither a rollout folder nor a collect folder with wiping episodes")
    return [(p, int(r["seed"]), r["metrics"]["stain_family"]) for p, r in rows]


def carry(wbc: WBC, stream: Path, seed: int, family: str) -> dict | None:
    task, _ = make_task("wipe", seed, variant=family)
    y0, y1, z0, z1 = task.stain_boxes()[0]
    st = read_stream(stream)
    e = wbc.ee_positions_world(st["arm_q"], st["gt_base_pos"], st["gt_base_quat_wxyz"])
    speed = np.linalg.norm(st["gt_base_vel"][:, :2], axis=1)
    at_board = np.abs(task.face_x(e[:, 2]) - e[:, 0]) < NEAR_BOARD_M  # not the table, the pick
    touched = np.cumsum((st["gt_wrench_ee"][:, 0] < -TOUCH_N) & at_board) > 0
    drive = (st["stage"] == WIPING_STAGE) & (st["gt_base_pos"][:, 0] > DRIVE_FROM_X_M) & (speed > DRIVE_SPEED_MPS)
    way = np.flatnonzero(drive & ~touched)
    if len(way) < 50:
        return None  # never drove to the board with the eraser
    first = np.flatnonzero(touched)
    return {
        "seed": seed,
        "stain_family": family,
        "carry_z_m": float(np.median(e[way, 2])),
        "stain_mid_z_m": (z0 + z1) / 2,
        "base_y_at_touch_m": float(st["gt_base_pos"][first[0], 1]) if len(first) else None,
        "stain_mid_y_m": (y0 + y1) / 2,
    }


def summarise(rows: list[dict]) -> dict:
    zc, zs = np.array([r["carry_z_m"] for r in rows]), np.array([r["stain_mid_z_m"] for r in rows])
    out = {"n": len(rows), "carry_z_mean_m": zc.mean(), "carry_z_sd_m": zc.std(), "stain_mid_z_sd_m": zs.std()}
    t = [r for r in rows if r["base_y_at_touch_m"] is not None]
    yb, ys = np.array([r["base_y_at_touch_m"] for r in t]), np.array([r["stain_mid_y_m"] for r in t])
    out |= {"n_touch": len(t), "base_y_at_touch_sd_m": yb.std() if len(t) else None}
    if len(rows) >= 3:
        out["corr_carry_z_stain_z"] = float(np.corrcoef(zs, zc)[0, 1])
    if len(t) >= 3:
        out["corr_base_y_stain_y"] = float(np.corrcoef(ys, yb)[0, 1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sources", nargs="+", help="collect folders or rollout folders")
    add_json_arg(ap, "docs/policy/carry_height.json")
    args = ap.parse_args()
    wbc, out = WBC(), {}
    for src in args.sources:
        rows = [r for ep in episodes(src) if (r := carry(wbc, *ep)) is not None]
        if not rows:
            print(f"{src}: no episode drives to the board with the eraser")
            continue
        s = summarise(rows)
        out[src] = {"summary": s, "episodes": rows}
        line = f"{src}: n={s['n']} carry z {s['carry_z_mean_m']:.3f} m (sd {100 * s['carry_z_sd_m']:.1f} cm)"
        if "corr_carry_z_stain_z" in s:
            line += f", corr with stain z {s['corr_carry_z_stain_z']:+.2f}"
            line += f" (stain sd {100 * s['stain_mid_z_sd_m']:.1f} cm)"
        if "corr_base_y_stain_y" in s:
            line += f"; base y at touch sd {100 * s['base_y_at_touch_sd_m']:.1f} cm"
            line += f", corr {s['corr_base_y_stain_y']:+.2f}"
        print(line)
        if s["n"] < 3:
            for r in rows:
                by = r["base_y_at_touch_m"]
                print(
                    f"  seed {r['seed']}: carry z {r['carry_z_m']:.3f} m (stain {r['stain_mid_z_m']:.3f}),"
                    f" base y at touch {'–' if by is None else f'{by:+.3f}'} (stain {r['stain_mid_y_m']:+.3f})"
                )
    write_figures(args.json, {"sources": out})


if __name__ == "__main__":
    main()
