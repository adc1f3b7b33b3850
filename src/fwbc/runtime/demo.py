"""`fwbc demo` (`make demo`): the whole system in closed loop. The shipped FWBC policy (π0.5 tiny
preset with force tokens from HSR-Force, compensation on) drives one door-with-closer and one
wiping episode on seeds no policy was trained on; the same seeds run again with compensation off.
Writes per task: the episode logs, an mp4 of the third-person camera with the estimated and true
hand force overlaid, and a plot (force estimate vs truth, stage, base drift on vs off)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fwbc.data.stream import read_stream  # noqa: E402
from fwbc.interaction import WrenchProjector  # noqa: E402
from fwbc.runtime.episode import rollout  # noqa: E402
from fwbc.runtime.video import VideoLog  # noqa: E402

DEMO_SEEDS = {"door": 9001, "wipe": 9002}  # not among any training or benchmark seeds (docs/runtime.md)


def estimated_force_n(st: dict) -> np.ndarray:
    proj = WrenchProjector()
    return np.array(
        [np.linalg.norm(proj.step(q, tau)[0][:3]) for q, tau in zip(st["arm_q"], st["tau_ext_hat"], strict=True)]
    )


def plot_rollouts(st_on: dict, st_off: dict, path: Path, title: str) -> Path:
    t = st_on["t_s"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    ax = axes[0]
    f_true, f_est = np.linalg.norm(st_on["gt_wrench_ee"][:, :3], axis=1), estimated_force_n(st_on)
    ax.plot(t, f_true, label="true |f| at the hand", lw=1.2)
    ax.plot(t, f_est, label="HSR-Force estimate (live)", lw=1.0, alpha=0.85)
    top = 1.3 * max(np.nanpercentile(f_est, 98), f_true.max(), 5.0)
    ax.set_ylim(0, top)  # spikes beyond are clipped here (their size is in demo.json)
    ax.set_ylabel("|f_E| (N)")
    ax.legend(loc="upper left", fontsize=8)
    axes[1].step(t, st_on["stage"], where="post", label="compensation on")
    axes[1].step(st_off["t_s"], st_off["stage"], where="post", ls="--", label="compensation off")
    axes[1].set_ylabel("stage reached")
    axes[1].set_ylim(-0.2, 5.2)
    axes[1].legend(loc="upper left", fontsize=8)
    for st, lab, ls in ((st_on, "compensation on", "-"), (st_off, "compensation off", "--")):
        p = st["gt_base_pos"][:, :2]
        axes[2].plot(st["t_s"], 100 * np.linalg.norm(p - p[0], axis=1), ls=ls, label=lab)
    axes[2].plot(t, 100 * np.abs(st_on["comp_residual"][:, 0]), lw=0.8, label="|Δvx| residual (cm/s)")
    axes[2].set_ylabel("base travel (cm)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def demo(out: str | Path = "fwbc_out", policy: str = "tiny_estimated", max_seconds: float | None = None, progress=True):
    out = Path(out)
    rows = []
    for task, seed in DEMO_SEEDS.items():
        runs = {}
        for comp in ("on", "off"):
            subs = [VideoLog(out / f"{task}_fwbc.mp4")] if comp == "on" else []
            runs[comp] = rollout(
                policy,
                task,
                seed,
                out / task / f"compensation_{comp}",
                compensation=comp,
                max_seconds=max_seconds,
                progress=progress,
                subscribers=subs,
            )
        st_on, st_off = (read_stream(runs[c]["stream"]) for c in ("on", "off"))
        png = plot_rollouts(st_on, st_off, out / f"{task}_fwbc.png", f"{policy} on {task}, seed {seed}")
        f_true = np.linalg.norm(st_on["gt_wrench_ee"][:, :3], axis=1)
        row = {
            "task": task,
            "seed": seed,
            "stage_on": runs["on"]["stage"],
            "stage_off": runs["off"]["stage"],
            "stages_reached": runs["on"]["stage_names"],
            "max_true_force_n": round(float(f_true.max()), 2),
            "force_mae_n": round(float(np.nanmean(np.abs(estimated_force_n(st_on) - f_true))), 2),
            "max_estimated_force_n": round(float(np.nanmax(estimated_force_n(st_on))), 1),
            "base_travel_on_m": round(
                float(np.linalg.norm(st_on["gt_base_pos"][-1, :2] - st_on["gt_base_pos"][0, :2])), 3
            ),
            "base_travel_off_m": round(
                float(np.linalg.norm(st_off["gt_base_pos"][-1, :2] - st_off["gt_base_pos"][0, :2])), 3
            ),
            "wall_s": round(runs["on"]["wall_s"] + runs["off"]["wall_s"], 1),
            "video": str(out / f"{task}_fwbc.mp4"),
            "plot": str(png),
        }
        rows.append(row)
        print(
            f"{task:<5} seed {seed}: stage {row['stage_on']}/5 with compensation, {row['stage_off']}/5 without "
            f"({', '.join(row['stages_reached']) or 'none'}); max true |f| {row['max_true_force_n']} N, "
            f"estimate MAE {row['force_mae_n']} N; video {row['video']}, plot {row['plot']}",
            flush=True,
        )
    (out / "demo.json").write_text(json.dumps(rows, indent=2))
    return rows
