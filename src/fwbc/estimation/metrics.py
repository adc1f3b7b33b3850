"""The paper's estimator metrics (Table 1) and the shared residual-to-force adapter.

Definitions (docs/estimation.md):
- zero-load Force MAE: mean ‖f̂‖ (N) over free-motion frames of the excitation and touch recordings,
  pooled (the touch recordings' frames between taps are free motion too);
- all-free / dynamic-free τ MAE: mean |τ̂_ext| over joints and the same free frames (dynamic:
  ‖q̇‖ > 0.5 rad/s);
- τ R90 static / dynamic: median over episodes of the per-episode 90th percentile of ‖τ̂_ext‖ on free
  frames with ‖q̇‖ < 0.1 rad/s / > 0.5 rad/s (excitation and touch recordings);
- Touch AUC: contact score ‖τ̂_ext‖ against `gt_contact` on the touch recordings, pooled;
- Door-phase AUC: the same score against phase ∈ {touch, transition, contact-hold} (positive) vs `free`
  (negative) on door episodes, pooled (release frames excluded);
- known-load Frame / Episode MAE, static / dynamic: on calibration frames holding the payload,
  |‖f̂‖ − ‖f_gt‖| with ‖f_gt‖ the simulator's true load at E (= m‖g − a‖), per frame / per episode
  (means compared), static ‖q̇‖ < 0.05 rad/s, dynamic otherwise.
ROC AUC by midranks; NaN (and flagged) with one class; constant scores give 0.5; non-finite scores
dropped and counted.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata

from fwbc.estimation.features import free_motion_mask
from fwbc.interaction.wrench import WrenchProjector

DYNAMIC_RPS = 0.5
STATIC_RPS = 0.1
CALIB_STATIC_RPS = 0.05
CONTACT_PHASES = ("touch", "transition", "contact-hold")


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> tuple[float, int]:
    """(AUC, number of dropped non-finite scores)."""
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, dtype=bool)
    ok = np.isfinite(s)
    s, y = s[ok], y[ok]
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan"), int((~ok).sum())
    ranks = rankdata(s)  # midranks: ties count one half
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg)), int((~ok).sum())


class ForceAdapter:
    """NEXT, GMO-SI and HSR-Force share this: τ̂_ext → DLS wrench at E → ‖f̂‖."""

    def __init__(self) -> None:
        self.proj = WrenchProjector()

    def force_n(self, arm_q: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        w_ee, _ = self.proj.batch(arm_q, tau_ext)
        return np.linalg.norm(w_ee[:, :3], axis=1)


def _speed(st):
    return np.linalg.norm(st["arm_dq"], axis=1)


def episode_metrics(kind: str, st: dict, tau: np.ndarray | None, force: np.ndarray) -> dict:
    """Per-episode pieces; `kind` ∈ excite, touch, door, calib."""
    out: dict = {"kind": kind}
    speed = _speed(st)
    free = free_motion_mask(st)
    s = np.linalg.norm(tau, axis=1) if tau is not None else force
    if kind in ("excite", "touch"):
        out["free_force"] = force[free & np.isfinite(force)]
        if tau is not None:
            out["free_tau_abs"] = np.abs(tau[free])
            out["dyn_tau_abs"] = np.abs(tau[free & (speed > DYNAMIC_RPS)])
            for name, sel in (
                ("r90_static", free & (speed < STATIC_RPS)),
                ("r90_dynamic", free & (speed > DYNAMIC_RPS)),
            ):
                v = np.linalg.norm(tau[sel], axis=1)
                out[name] = float(np.percentile(v, 90)) if len(v) >= 20 else float("nan")
    if kind == "touch":
        out["touch_scores"], out["touch_labels"] = s, np.asarray(st["gt_contact"], bool)
    if kind == "door":
        phase = np.asarray(st["phase"])
        sel = np.isin(phase, (*CONTACT_PHASES, "free"))
        out["door_scores"], out["door_labels"] = s[sel], np.isin(phase[sel], CONTACT_PHASES)
    if kind == "calib":
        load = np.asarray(st["payload_kg"]) > 0
        f_gt = np.linalg.norm(st["gt_wrench_ee"][:, :3], axis=1)
        for name, sel in (
            ("static", load & (speed < CALIB_STATIC_RPS)),
            ("dynamic", load & (speed >= CALIB_STATIC_RPS)),
        ):
            ok = sel & np.isfinite(force)
            out[f"frame_err_{name}"] = np.abs(force[ok] - f_gt[ok])
            out[f"episode_err_{name}"] = (
                float(abs(force[ok].mean() - f_gt[ok].mean())) if ok.sum() > 10 else float("nan")
            )
    return out


def aggregate(per_episode: list[dict], has_tau: bool = True) -> dict:
    cat = lambda key: (
        np.concatenate([e[key] for e in per_episode if key in e and len(e[key])])
        if any(  # noqa: E731
            key in e and len(e[key]) for e in per_episode
        )
        else np.array([])
    )
    med = lambda key: (
        float(np.nanmedian([e[key] for e in per_episode if key in e]))
        if any(  # noqa: E731
            key in e and np.isfinite(e[key]) for e in per_episode
        )
        else float("nan")
    )
    mean = lambda key: (
        float(np.nanmean([e[key] for e in per_episode if key in e]))
        if any(  # noqa: E731
            key in e and np.isfinite(e[key]) for e in per_episode
        )
        else float("nan")
    )
    res = {"force_mae_zero_load_n": float(np.mean(cat("free_force"))) if len(cat("free_force")) else float("nan")}
    if has_tau:
        res["tau_mae_all_free_nm"] = float(np.mean(cat("free_tau_abs"))) if len(cat("free_tau_abs")) else float("nan")
        res["tau_mae_dynamic_free_nm"] = float(np.mean(cat("dyn_tau_abs"))) if len(cat("dyn_tau_abs")) else float("nan")
        res["tau_r90_static_nm"] = med("r90_static")
        res["tau_r90_dynamic_nm"] = med("r90_dynamic")
    else:
        for k in ("tau_mae_all_free_nm", "tau_mae_dynamic_free_nm", "tau_r90_static_nm", "tau_r90_dynamic_nm"):
            res[k] = None
    res["touch_auc"], res["touch_auc_dropped"] = roc_auc(cat("touch_scores"), cat("touch_labels"))
    res["door_phase_auc"], res["door_auc_dropped"] = roc_auc(cat("door_scores"), cat("door_labels"))
    for name in ("static", "dynamic"):
        fe = cat(f"frame_err_{name}")
        res[f"known_load_frame_mae_{name}_n"] = float(np.mean(fe)) if len(fe) else float("nan")
        res[f"known_load_episode_mae_{name}_n"] = mean(f"episode_err_{name}")
    res["episodes"] = {k: sum(e["kind"] == k for e in per_episode) for k in ("excite", "touch", "door", "calib")}
    return res


def bootstrap_intervals(
    per_seed: list[list[dict]], kinds: list[str], has_tau: bool, resamples: int = 200, seed: int = 0
) -> dict[str, tuple[float, float]]:
    """95 % percentile intervals over episodes of the seed-mean of every metric: the episodes are
    resampled with replacement within each recording kind (the same draw for every seed and, through
    `seed`, for every method: paired), each resample aggregated as the table is."""
    rng = np.random.default_rng(seed)
    by_kind = {k: np.flatnonzero(np.asarray(kinds) == k) for k in dict.fromkeys(kinds)}
    draws: dict[str, list[float]] = {}
    for _ in range(resamples):
        idx = np.concatenate([rng.choice(ix, len(ix)) for ix in by_kind.values()])
        seed_rows = [aggregate([eps[i] for i in idx], has_tau) for eps in per_seed]
        for key in seed_rows[0]:
            vals = [r[key] for r in seed_rows]
            if all(isinstance(v, float) for v in vals):
                draws.setdefault(key, []).append(float(np.nanmean(vals)) if np.isfinite(vals).any() else np.nan)
    out = {}
    for key, v in draws.items():
        a = np.asarray(v, float)
        a = a[np.isfinite(a)]
        out[key] = (float(np.percentile(a, 2.5)), float(np.percentile(a, 97.5))) if len(a) else (np.nan, np.nan)
    return out


COLUMNS = [
    ("force_mae_zero_load_n", "Force MAE (N) ↓", "min"),
    ("tau_mae_all_free_nm", "τ MAE all-free ↓", "min"),
    ("tau_mae_dynamic_free_nm", "τ MAE dyn-free ↓", "min"),
    (("tau_r90_static_nm", "tau_r90_dynamic_nm"), "τ R90 stat/dyn ↓", "min"),
    ("touch_auc", "Touch AUC ↑", "max"),
    ("door_phase_auc", "Door-phase AUC ↑", "max"),
    (("known_load_frame_mae_static_n", "known_load_frame_mae_dynamic_n"), "Frame MAE stat/dyn (N) ↓", "min"),
    (("known_load_episode_mae_static_n", "known_load_episode_mae_dynamic_n"), "Episode MAE stat/dyn (N) ↓", "min"),
]


def _fmt(mean, sd=None):
    if mean is None or (isinstance(mean, float) and not np.isfinite(mean)):
        return "–"
    return f"{mean:.2f}" if sd is None else f"{mean:.2f} ({sd:.2f})"


def summarise_seeds(results: list[dict]) -> dict:
    """Mean and s.d. over seeds for every numeric metric."""
    out = {}
    for k in results[0]:
        vals = [r[k] for r in results]
        if all(isinstance(v, (int, float)) and v is not None for v in vals):
            arr = np.array(vals, float)
            out[k] = (float(np.nanmean(arr)), float(np.nanstd(arr)) if len(arr) > 1 else None)
        else:
            out[k] = (vals[0], None)
    return out


def markdown_table(rows: dict[str, dict], intervals: dict[str, dict] | None = None) -> str:
    """rows: name → summarise_seeds(...) output: mean (s.d. over seeds); with `intervals` (name →
    bootstrap_intervals(...)) each cell also shows the 95 % interval over episodes, [lo, hi]."""
    head = "| Method | " + " | ".join(c[1] for c in COLUMNS) + " |"
    sep = "|---" * (len(COLUMNS) + 1) + "|"
    lines = [head, sep]
    for name, r in rows.items():
        ci = (intervals or {}).get(name, {})
        cells = []
        for key, _, _ in COLUMNS:
            keys = key if isinstance(key, tuple) else (key,)
            parts = []
            for k in keys:
                if not (r.get(k) and r[k][0] is not None):
                    parts.append("–")
                    continue
                text = _fmt(*r[k])
                if k in ci and np.isfinite(ci[k]).all() and text != "–":
                    text += f" [{ci[k][0]:.2f}, {ci[k][1]:.2f}]"
                parts.append(text)
            cells.append("/".join(parts))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def latex_table(rows: dict[str, dict], intervals: dict[str, dict] | None = None) -> str:
    md = markdown_table(rows, intervals).splitlines()
    body = [" & ".join(c.strip() for c in line.strip("|").split("|")) + r" \\" for line in md[2:]]
    head = " & ".join(c.strip() for c in md[0].strip("|").split("|")) + r" \\"
    cols = "l" + "c" * len(COLUMNS)
    return (
        "\n".join(
            [r"\begin{tabular}{" + cols + "}", r"\toprule", head, r"\midrule", *body, r"\bottomrule", r"\end{tabular}"]
        )
        .replace("↓", r"$\downarrow$")
        .replace("↑", r"$\uparrow$")
        .replace("τ", r"$\tau$")
    )
