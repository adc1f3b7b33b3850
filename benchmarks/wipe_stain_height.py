"""Does a wiping policy's cleaning follow the stain? Cleaned fraction against where each trial's stain lies.

The trial records hold the seed and stain family, so the task (and its stain, privileged) is rebuilt
here. Per trial: the stain's extent on the board (y and z, world metres, no margin) and the cleaned
fraction. Over the trials that touched the board (peak normal force above 1 N): the correlation of
the cleaned fraction with the stain's centre height and with its distance aside of the board's
centre, each with a 95 % bootstrap interval, and the mean cleaned fraction of the trials whose stain
reaches the height band `--band Z0 Z1` (where traced presses sit) against those whose stain does not.
A policy that reads the stain from its images cleans about as well wherever the stain lies; one that
presses at a learned mean height cleans only the stains that reach that height. Its offline counterpart,
on a collected folder's frames rather than closed-loop trials: benchmarks/stain_targeting.py.
Run: python benchmarks/wipe_stain_height.py RECORD [RECORD ...] [--band 0.78 0.81] [--json OUT]
(RECORD: a `fwbc bench success --out` folder of wiping trials, or its trials.jsonl)"""

from __future__ import annotations

import argparse

import numpy as np
from paired_records import TOUCH_N, read_record

from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.tasks import make_task


def stain_extent(seed: int, stain_family: str) -> dict[str, float]:
    """The union of a wiping trial's stain regions on the board: y and z bounds and centre (m)."""
    task, _ = make_task("wipe", seed, variant=stain_family)
    b = np.array(task.stain_boxes(margin_m=0.0))
    y0, y1, z0, z1 = b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max()
    return {"y_min": y0, "y_max": y1, "z_min": z0, "z_max": z1, "y_centre": (y0 + y1) / 2, "z_centre": (z0 + z1) / 2}


def _corr_ci(x: np.ndarray, y: np.ndarray, n_boot: int = 5000, seed: int = 0) -> tuple[float, list[float]]:
    """Pearson correlation and its 95 % percentile-bootstrap interval (trials resampled)."""
    r = float(np.corrcoef(x, y)[0, 1])
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n_boot):
        i = rng.integers(0, len(x), len(x))
        if np.ptp(x[i]) > 0 and np.ptp(y[i]) > 0:
            draws.append(np.corrcoef(x[i], y[i])[0, 1])
    if not draws:  # every resample constant in x or y: no interval
        return r, [float("nan"), float("nan")]
    return r, [float(np.percentile(draws, 2.5)), float(np.percentile(draws, 97.5))]


def stain_height(records: list[str], band_m: tuple[float, float] = (0.78, 0.81)) -> dict:
    rows = []
    for path in records:
        for seed, t in sorted(read_record(path).items()):
            if not t["task"].startswith("wipe"):
                raise ValueError(f"{path}: seed {seed} is a {t['task']} trial, not wiping")
            m = t["metrics"]
            ext = stain_extent(seed, m["stain_family"])
            rows.append(
                {
                    "record": str(path),
                    "seed": seed,
                    "stain_family": m["stain_family"],
                    **ext,
                    "cleaned": float(m["cleaned_fraction"]),
                    "touched": bool(m["max_normal_force_n"] > TOUCH_N),
                }
            )
    touched = [r for r in rows if r["touched"]]
    out = {"band_m": list(band_m), "n_trials": len(rows), "n_touched": len(touched), "trials": rows}
    if len(touched) >= 3:
        c = np.array([r["cleaned"] for r in touched])
        for name, key in (("corr_cleaned_z_centre", "z_centre"), ("corr_cleaned_abs_y_centre", "y_centre")):
            x = np.abs([r[key] for r in touched]) if key == "y_centre" else np.array([r[key] for r in touched])
            r, ci = _corr_ci(x, c)
            out[name] = {"r": r, "ci95": ci}
        reaches = np.array([r["z_min"] <= band_m[1] and r["z_max"] >= band_m[0] for r in touched])
        for name, sel in (("cleaned_stain_reaches_band", reaches), ("cleaned_stain_misses_band", ~reaches)):
            out[name] = {"mean": float(c[sel].mean()) if sel.any() else None, "n": int(sel.sum())}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records", nargs="+")
    ap.add_argument(
        "--band",
        nargs=2,
        type=float,
        default=(0.78, 0.81),
        metavar=("Z0", "Z1"),
        help="height band (world z, m) to split the touched trials by (default: 0.78 0.81)",
    )
    add_json_arg(ap, "docs/policy/stain_height_reacharrival140_handover2.json")
    a = ap.parse_args()
    figures = stain_height(a.records, tuple(a.band))
    for r in figures["trials"]:
        where = f"y {r['y_min']:+.2f}…{r['y_max']:+.2f} z {r['z_min']:.2f}…{r['z_max']:.2f}"
        touch = "" if r["touched"] else "  (no touch)"
        print(f"{r['seed']} {r['stain_family']:3s} stain {where}  cleaned {r['cleaned']:.2f}{touch}")
    print(f"{figures['n_touched']} of {figures['n_trials']} trials touched")
    for name in ("corr_cleaned_z_centre", "corr_cleaned_abs_y_centre"):
        if name in figures:
            lo, hi = figures[name]["ci95"]
            print(f"{name}: {figures[name]['r']:+.2f} [{lo:+.2f}, {hi:+.2f}]")
    for name in ("cleaned_stain_reaches_band", "cleaned_stain_misses_band"):
        if name in figures and figures[name]["mean"] is not None:
            print(f"{name} {figures['band_m']}: mean {figures[name]['mean']:.3f} over {figures[name]['n']} trials")
    write_figures(a.json, figures)


if __name__ == "__main__":
    main()
