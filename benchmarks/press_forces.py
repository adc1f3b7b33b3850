"""How hard the hand presses in collected wiping folders: per folder, over the ticks where the
operator's force intent is on (|f| > 1 N: its press and strokes), the ground-truth contact force at
the hand (|F| of `gt_wrench_ee`, N) as 5th / 50th / 95th percentiles and peak, the shares above the
board's 35 N window and below its 8 N, and per episode the stage reached, the cleaned fraction and
whether the board was marked. For DART press noise (`--inject-noise press=N`): the clean folder of
the same seeds against the noisy one. `--estimate`: also what the shipped HSR-Force makes of it (the
DLS force magnitude ‖f̂‖ at E, `fwbc.estimation.replay.estimate_stream`) per band of the true force
while pressing, and their correlation — whether a policy's force tokens can tell an overshoot.
Run: python benchmarks/press_forces.py FOLDER [FOLDER …] [--estimate] [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fwbc.data.collect import read_manifest
from fwbc.data.stream import read_stream
from fwbc.estimation.replay import estimate_stream
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.actors import PRESSING_N

WINDOW_N = (8.0, 35.0)  # the wiping task's cleaning window (docs/tasks.md)
BANDS_N = (0.0, 8.0, 35.0, 60.0, np.inf)  # below, inside and above the window, far above


def press_forces(folder: Path, estimate: bool = False) -> dict:
    rows = read_manifest(folder)
    if not rows:
        raise SystemExit(f"{folder}: no episodes (no manifest.jsonl)")
    forces, estimates, per_episode = [], [], []
    for r in rows:
        st = read_stream(folder / r["stream"])
        pressing = np.linalg.norm(np.asarray(st["force_intent"], np.float64), axis=1) > PRESSING_N
        f = np.linalg.norm(np.asarray(st["gt_wrench_ee"], np.float64)[pressing, :3], axis=1)
        forces.append(f)
        if estimate:
            est = estimate_stream(st)
            estimates.append(np.where(est["valid"], est["force_hat_n"], np.nan)[pressing])
        m = r.get("metrics", {})
        per_episode.append(
            {
                "episode": r["episode"],
                "stage": r["stage"],
                "cleaned": round(float(m.get("cleaned_fraction", np.nan)), 3),
                "marked": bool(m.get("board_marked", 0) > 0),
                "peak_n": round(float(f.max()), 1) if len(f) else None,
            }
        )
    f = np.concatenate(forces)
    seen = {}
    if estimate:
        e = np.concatenate(estimates)
        ok = np.isfinite(e)
        band = np.digitize(f, BANDS_N[1:-1])
        seen = {
            "estimate_corr": round(float(np.corrcoef(f[ok], e[ok])[0, 1]), 3),
            "estimate_by_true_band": [
                {
                    "true_n": [BANDS_N[b], BANDS_N[b + 1]],
                    "ticks": int((band[ok] == b).sum()),
                    "true_mean_n": round(float(f[ok][band[ok] == b].mean()), 1) if (band[ok] == b).any() else None,
                    "estimate_mean_n": round(float(e[ok][band[ok] == b].mean()), 1) if (band[ok] == b).any() else None,
                }
                for b in range(len(BANDS_N) - 1)
            ],
        }
    return {
        "folder": str(folder),
        "episodes": len(rows),
        "all_five_stages": sum(e["stage"] == 5 for e in per_episode),
        "boards_marked": sum(e["marked"] for e in per_episode),
        "pressing_ticks": int(len(f)),
        "force_p5_p50_p95_n": [round(float(x), 1) for x in np.percentile(f, [5, 50, 95])],
        "force_peak_n": round(float(f.max()), 1),
        "share_above_window": round(float(np.mean(f > WINDOW_N[1])), 3),
        "share_below_window": round(float(np.mean(f < WINDOW_N[0])), 3),
        **seen,
        "per_episode": per_episode,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--estimate", action="store_true", help="also the shipped HSR-Force's ‖f̂‖ per band of true force")
    add_json_arg(ap, "docs/policy/press_forces_wpress861.json")
    args = ap.parse_args()
    out = [press_forces(d, args.estimate) for d in args.folders]
    for o in out:
        print(
            f"{o['folder']}: {o['episodes']} episodes, {o['all_five_stages']} all five stages, "
            f"{o['boards_marked']} marked; pressing {o['pressing_ticks']} ticks, |F| p5/p50/p95 "
            f"{o['force_p5_p50_p95_n']} N, peak {o['force_peak_n']} N, above 35 N {o['share_above_window']:.1%}, "
            f"below 8 N {o['share_below_window']:.1%}"
        )
        if "estimate_corr" in o:
            bands = ", ".join(
                f"{b['true_n'][0]:g}–{b['true_n'][1]:g} N: {b['true_mean_n']} → {b['estimate_mean_n']} ({b['ticks']})"
                for b in o["estimate_by_true_band"]
            )
            print(f"  HSR-Force ‖f̂‖ against true |F| while pressing: r = {o['estimate_corr']}; {bands}")
    write_figures(args.json, {"folders": out})


if __name__ == "__main__":
    main()
