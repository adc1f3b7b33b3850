"""Where do the wiping strokes go? The hand's path on the board, coloured by force, over the stain.

For each wiping rollout folder (`fwbc rollout … --task wipe`, e.g. a policy with `--handover-stage 2
--handover-state wipe` beside the operator's own episode with `--handover-stage 4`) this draws the
hand's world (y, z) — forward kinematics of the measured arm joints from the true base pose — on every
tick it presses on the board (E within 8 cm of the face, true force at E along the board's normal
above 1 N), coloured by that force, with the task's stain regions and the 8–35 N window on the
colour bar; ticks driven by the policy (squares) and by the operator (dots) get different markers.
Printed per rollout: the seconds touching, inside and above the window (the task's own `touch_s`,
`in_window_s`, `above_window_s`), the cleaned fraction, and the pressing hand's heights as the
raster's rows (z rounded to 1 cm, the rows held ≥ 0.3 s).
Run: python benchmarks/stroke_trace.py ROLLOUT_DIR [ROLLOUT_DIR …] --png OUT.png [--json OUT.json]"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fwbc.control.wbc import WBC
from fwbc.data.stream import read_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.tasks import make_task

ROW_HOLD_S = 0.3
NEAR_BOARD_M = 0.08  # E within this of the board's face (the eraser held in front of it)


def board_presses(task, hand_world_m: np.ndarray, force_world_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per tick: the force at E along the board's normal (N; the board pushes E back, the carried
    eraser's weight is not along it) and whether E presses on the board there."""
    normal_n = -force_world_n @ task.face_normal_world()
    at_board = np.abs(task.face_x(hand_world_m[:, 2]) - hand_world_m[:, 0]) < NEAR_BOARD_M  # not the table, the pick
    return normal_n, (normal_n > task.touch_n) & at_board


def raster_rows(z_m: np.ndarray, hz: float = 200.0) -> list[int]:
    """The heights (cm, rounded) the pressing hand holds for at least ROW_HOLD_S: the raster's rows."""
    values, counts = np.unique(np.round(np.asarray(z_m) * 100).astype(int), return_counts=True)
    return [int(v) for v, c in zip(values, counts, strict=True) if c / hz >= ROW_HOLD_S]


def trace(folder: Path, wbc: WBC) -> dict:
    meta = json.loads((folder / "rollout_ep_000000.json").read_text())
    task, _ = make_task("wipe", int(meta["seed"]), variant=meta["metrics"]["stain_family"])
    st = read_stream(folder / "stream" / "ep_000000.parquet")
    e = wbc.ee_positions_world(st["arm_q"], st["gt_base_pos"], st["gt_base_quat_wxyz"])
    force_n, touch = board_presses(task, e, np.asarray(st["gt_wrench_ee"], float)[:, :3])
    policy = np.asarray(st["action_source"]).astype(str) != "operator"
    rows = raster_rows(e[touch, 2])
    m = meta["metrics"]
    return {
        "folder": str(folder),
        "seed": int(meta["seed"]),
        "stain_boxes_m": [[round(float(v), 3) for v in b] for b in task.stain_boxes()],
        **{k: round(float(m[k]), 3) for k in ("touch_s", "in_window_s", "above_window_s", "cleaned_fraction")},
        "rows_z_cm": rows,
        "_plot": (e[touch, 1], e[touch, 2], force_n[touch], policy[touch]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--png", required=True)
    add_json_arg(ap, "docs/policy/stroke_trace_33000.json")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    wbc = WBC()
    results = [trace(Path(f), wbc) for f in args.folders]
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 4), squeeze=False)
    for ax, r in zip(axes[0], results, strict=True):
        y, z, f, pol = r.pop("_plot")
        for y0, y1, z0, z1 in r["stain_boxes_m"]:
            ax.add_patch(Rectangle((y0, z0), y1 - y0, z1 - z0, fill=False, ec="0.3", ls="--"))
        sc = None
        for mask, marker in ((~pol, "o"), (pol, "s")):
            if mask.any():
                sc = ax.scatter(y[mask], z[mask], c=f[mask], s=4, marker=marker, cmap="coolwarm", vmin=0, vmax=70)
        if sc is not None:
            bar = fig.colorbar(sc, ax=ax, label="normal force at E (N)")
            for lim in (8, 35):
                bar.ax.axhline(lim, color="k", lw=0.8)
        ax.set_title(f"{Path(r['folder']).name}\ncleaned {r['cleaned_fraction']:.0%}", fontsize=9)
        ax.set_xlabel("world y (m)")
        ax.set_ylabel("world z (m)")
        ax.invert_xaxis()  # as the robot sees the board: +y on its left
        ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    Path(args.png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=120)
    for r in results:
        print(
            f"{Path(r['folder']).name}: seed {r['seed']}, touching {r['touch_s']} s "
            f"(in window {r['in_window_s']}, above {r['above_window_s']}), cleaned {r['cleaned_fraction']}, "
            f"rows at z {r['rows_z_cm']} cm; stain {r['stain_boxes_m']}"
        )
    write_figures(args.json, {"rollouts": results})


if __name__ == "__main__":
    main()
