"""`fwbc bench success`: the paper's closed-loop stage-success table and component ablation, with
bootstrap confidence intervals and paired differences (docs/benchmark.md).

A trial is a pure function (variant, task, seed) → record (`run_trial`): the same seed builds the
same scene, the same task randomisation and the same flow-matching noise for every variant, so
variants are compared on paired trials. A force source may be given several checkpoints (training
runs of one recipe with different training seeds, `--policies estimated=RUN_A+RUN_B`): trial seeds
then run the checkpoints in turn, three consecutive seeds each (`replicate_for_seed`), and every
interval resamples the training runs as well as the trials in them (a two-level bootstrap), so a
table reports the recipe, not one lucky run. Trials run in-process, in `--workers` processes, or as
Ray tasks (`--ray ADDRESS`, the optional `ray` extra); every finished record is appended to a
resumable JSONL log (`fwbc.eval.trials.TrialLog`), so a killed run continues where it stopped.

Variants (policies by force source; the checkpoints are arguments, defaults in POLICIES):
  pi05       no force tokens, no compensation (the π0.5 baseline)
  fi         force tokens from HSR-Force, no compensation ("FI only")
  fwbc       force tokens + compensation, both from HSR-Force (FWBC-VLA)
  fwbc_gt    ground-truth force into both pathways (FWBC-GT)
  pi05_hold  no force, the WBC's odometry velocity hold (a non-force baseline, issue 13)
  operator_* the scripted operator's reference rows (`fwbc bench operator`'s variants)
  fwbc_noise_xK, fwbc_delay_Dms   the estimate-quality sweep: `fwbc` with HSR-Force replaced in both
             pathways by the ground truth + K × HSR-Force's measured error, or late by D ms
             (`fwbc.estimation.degraded`; QUALITY_VARIANTS, plotted in OUT/estimate_quality.png)
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.eval.operator_bench import VARIANTS as OPERATOR_VARIANTS
from fwbc.eval.trials import TrialLog, check_names
from fwbc.sim.tasks.base import N_STAGES

# force source → the policy checkpoint (shipped name or folder) used for it; a list: training-run replicates
POLICIES: dict[str, str | list[str]] = {"none": "tiny_none", "estimated": "tiny_estimated", "gt": "tiny_gt"}
# the policy's execution settings a bench may fix for every policy variant (rollout's keywords), and
# the operator handover of a sub-skill evaluation (`handover_stage`: the operator drives K stages first;
# `handover_state`: and until it enters this state of its own)
INFERENCE_SETTINGS = (
    "n_action_steps",
    "noise_scale",
    "rtc",
    "temporal_ensemble",
    "latency_ms",
    "arm_speed_limit_rps",
    "arm_from_pose",
    "handover_stage",
    "handover_state",
)
HOLD_KI_PER_S = 4.0  # the odometry hold's integral gain (the operator bench's `hold` row)

VARIANTS: dict[str, dict] = {
    "pi05": {"force": "none", "compensation": "off"},
    "fi": {"force": "estimated", "compensation": "off"},
    "fwbc": {"force": "estimated", "compensation": "on"},
    "fwbc_gt": {"force": "gt", "compensation": "gt"},
    "pi05_hold": {"force": "none", "compensation": "off", "hold": True},
    **{f"operator_{k}": {"operator": k} for k in OPERATOR_VARIANTS},
}
NOISE_MULTIPLES = (0.0, 0.5, 1.0, 2.0, 4.0)
DELAYS_MS = (25, 50, 100)  # delay 0 is noise ×0
QUALITY_VARIANTS = {
    **{
        f"fwbc_noise_x{k:g}": {"force": "estimated", "compensation": "on", "degraded": (k, 0.0)}
        for k in NOISE_MULTIPLES
    },
    **{
        f"fwbc_delay_{d}ms": {"force": "estimated", "compensation": "on", "degraded": (0.0, d / 1e3)} for d in DELAYS_MS
    },
}
VARIANTS.update(QUALITY_VARIANTS)
TASKS = ("door", "door_no_closer", "wipe")
STAGE_NAMES = {
    "door": ("Approach", "Grasp", "Manipulate", "Push", "Cross"),
    "door_no_closer": ("Approach", "Grasp", "Manipulate", "Push", "Cross"),
    "wipe": ("Approach", "Pick", "Wiping", "Place", "Leave"),
}
# the paper's component ablation: (column, task, stage index reached), averaged in "average"
COMPONENTS = (
    ("handle press", "door", 3),  # Manipulate: the latch released by pressing the lever
    ("push w/o closer", "door_no_closer", 4),
    ("push w/ closer", "door", 4),
    ("board cleaned", "wipe", 3),  # Wiping: ≥ 85 % of the stains removed, board not marked
)


STAIN_PERIOD = 3  # wiping's stains: one in-domain seed, then two out-of-domain ones (the paper's 1 : 2)


def stain_family(seed: int) -> str:
    """Wiping's stain set for a seed: in-domain for one seed in three, out-of-domain for the other
    two (the paper's 1 : 2), exact over every block of STAIN_PERIOD consecutive seeds."""
    return "id" if seed % STAIN_PERIOD == 0 else "ood"


def replicate_for_seed(checkpoints: str | list[str], seed: int) -> tuple[str, int]:
    """The checkpoint a trial seed runs and its replicate index: blocks of STAIN_PERIOD (3) consecutive
    seeds per training run, the runs in turn ((seed // 3) mod R). Blocks of the stain period, so that
    each run gets wiping's 1 : 2 in-domain : out-of-domain mix (`stain_family`), where seed mod R would
    give one run every in-domain board when R = 3. The same for every variant, so pairs stay paired."""
    if isinstance(checkpoints, str):
        return checkpoints, 0
    if not checkpoints:
        raise ValueError("a force source needs at least one checkpoint")
    r = (seed // STAIN_PERIOD) % len(checkpoints)
    return checkpoints[r], r


def run_trial(
    variant: str,
    task: str,
    seed: int,
    policies: dict[str, str | list[str]] | None = None,
    video: str | None = None,
    max_seconds: float | None = None,
    task_params: tuple[str, ...] = (),
    inference: dict | None = None,
) -> dict:
    """One closed-loop trial → its record (stage reached, per-stage flags, fell, metrics).
    `max_seconds` shortens the task's time limit (smoke runs); None keeps it. `inference`: the
    policy's execution settings (`n_action_steps`, `noise_scale`, `rtc`, `temporal_ensemble`,
    `arm_speed_limit_rps`, `arm_from_pose`, `latency_ms` — a fixed inference latency in sim time, which makes the trial
    independent of how loaded the machine is; by default the measured wall time of each query;
    `fwbc.runtime.episode.rollout`),
    the same for every policy variant; None keeps each checkpoint's own."""
    from fwbc.control.wbc import WBCConfig
    from fwbc.runtime.episode import rollout

    check_names("variant", [variant], VARIANTS)
    check_names("task", [task], TASKS)
    spec = VARIANTS[variant]
    stains = stain_family(seed) if task == "wipe" else ""
    if "operator" in spec:
        from fwbc.eval.operator_bench import run_trial as operator_trial

        if max_seconds is not None:
            raise ValueError("max_seconds applies to policy variants only (the operator runs to its end)")
        rec = operator_trial(spec["operator"], "wipe_ood" if stains == "ood" else task, seed, task_params)
        rec.update(variant=variant, task=task, policy="scripted operator")
        return rec
    inference = _check_inference(inference)
    policy, replicate = replicate_for_seed((policies or POLICIES)[spec["force"]], seed)
    subscribers = []
    if video:
        from fwbc.runtime.video import VideoLog

        subscribers.append(VideoLog(video, image_px=240))
    wbc_config = WBCConfig(odometry_hold_ki_per_s=HOLD_KI_PER_S) if spec.get("hold") else None
    factory = None
    if "degraded" in spec:
        from fwbc.estimation.degraded import DegradedGroundTruth

        k, delay_s = spec["degraded"]
        factory = lambda sim: DegradedGroundTruth(sim, noise_scale=k, delay_s=delay_s, seed=seed)  # noqa: E731
    with tempfile.TemporaryDirectory() as tmp:
        r = rollout(
            policy,
            task,
            seed,
            tmp,
            compensation=spec["compensation"],
            variant=stains,
            wbc_config=wbc_config,
            subscribers=subscribers,
            max_seconds=max_seconds,
            task_params=tuple(task_params),
            estimator_factory=factory,
            **inference,
        )
    stage = int(r["stage"])
    return {
        "variant": variant,
        "task": task,
        "seed": seed,
        "policy": str(policy),
        "policy_step": r.get("policy_step"),  # {"step", "steps_planned"} of the checkpoint the trial ran
        "replicate": replicate,
        "stage": stage,
        "stages": [stage > k for k in range(N_STAGES)],
        "success": stage == N_STAGES,
        "fell": bool(r["fell"]),
        "seconds": r["sim_s"],
        "wall_s": r["wall_s"],
        "stage_times_s": r["stage_times_s"],
        "metrics": r["metrics"],
        "task_values": r["task_values"],
        "query": r["query"],
        **({"handover_s": r["handover_s"]} if "handover_s" in r else {}),
    }


def _check_inference(inference: dict | None) -> dict:
    inference = {k: v for k, v in (inference or {}).items() if v is not None}
    if unknown := set(inference) - set(INFERENCE_SETTINGS):
        raise ValueError(f"unknown inference settings {sorted(unknown)}; valid: {', '.join(INFERENCE_SETTINGS)}")
    return inference


def _trial_job(job: tuple) -> dict:
    return run_trial(*job)


def run_bench(
    variants: list[str],
    tasks: list[str],
    seeds: list[int],
    out_dir: str | os.PathLike,
    *,
    policies: dict[str, str | list[str]] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
    videos: bool = True,
    max_seconds: float | None = None,
    task_params: tuple[str, ...] = (),
    inference: dict | None = None,
    progress: bool = True,
    trial: Callable | None = None,
) -> list[dict]:
    """Every (variant, task, seed) trial not yet in OUT/trials.jsonl, then the tables, the funnel
    plot and the records (OUT/results.json). Videos: the first seed of every variant × task.
    OUT/bench.json keeps the settings a record depends on (policies, time limit, task params); continuing a run
    with other settings is refused, since its old and new trials would not be comparable."""
    check_names("variant", variants, VARIANTS)
    check_names("task", tasks, TASKS)
    if not seeds:
        raise ValueError("no seeds")
    policies = {**POLICIES, **(policies or {})}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    task_params = tuple(task_params)
    settings = {"policies": policies, "max_seconds": max_seconds, "task_params": list(task_params)}
    inference = _check_inference(inference)
    if inference:  # only when set, so that folders written before the key continue
        settings["inference"] = dict(inference)
    meta = out / "bench.json"
    if meta.exists() and (old := json.loads(meta.read_text())) != settings:
        raise ValueError(f"{out}: its trials were run with {old}, not {settings}: use another --out")
    meta.write_text(json.dumps(settings, indent=2))
    log = TrialLog(out / "trials.jsonl", key=lambda r: (r["variant"], r["task"], r["seed"]))
    todo = [(v, t, s) for s in seeds for t in tasks for v in variants if (v, t, s) not in log]
    vid = {}
    if videos:
        (out / "videos").mkdir(exist_ok=True)
        vid = {(v, t, seeds[0]): str(out / "videos" / f"{v}_{t}_{seeds[0]}.mp4") for v in variants for t in tasks}
        vid = {k: p for k, p in vid.items() if not VARIANTS[k[0]].get("operator")}
    jobs = [(v, t, s, policies, vid.get((v, t, s)), max_seconds, task_params, inference) for v, t, s in todo]
    if trial is not None:  # a caller's trial function (tests), run in-process
        stream = (log.append(rec) for rec in (trial(*job) for job in jobs))
    else:  # processes, Ray tasks or this process (fwbc.data.pool); each record is logged as soon as it exists
        from fwbc.data.pool import map_unordered

        stream = map_unordered(_trial_job, jobs, workers, ray_address=ray_address, on_result=log.append)
    for _ in tqdm(stream, total=len(todo), desc="bench success", unit="trial", disable=not progress):
        pass
    rows = [log.done[(v, t, s)] for s in seeds for t in tasks for v in variants]
    (out / "results.json").write_text(json.dumps(rows, indent=1))
    report = summarise(rows, variants, tasks)
    (out / "summary.json").write_text(json.dumps(report, indent=1))
    (out / "table.md").write_text(markdown(report))
    (out / "table.tex").write_text(latex(report))
    plot_funnel(report, out / "funnel.png")
    if any(v in QUALITY_VARIANTS for v in variants):
        (out / "estimate_quality.md").write_text(quality_markdown(rows, tasks))
        plot_quality(rows, tasks, out / "estimate_quality.png")
    return rows


# ---------------------------------------------------------------- statistics


def bootstrap_ci(x: np.ndarray, n_boot: int = 10_000, seed: int = 0, clusters=None) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean of x (rows resampled with replacement).
    `clusters` (one label per row, e.g. the training run each trial used): two levels — the
    clusters are resampled, then the rows within each drawn cluster, so the interval carries the
    spread between training runs too; one cluster is the plain bootstrap."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    labels = np.unique(clusters) if clusters is not None else np.zeros(1)
    if len(labels) < 2:
        means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    else:
        clusters = np.asarray(clusters)
        groups = [x[clusters == c] for c in labels]
        k = len(groups)
        total, count = np.zeros(n_boot), np.zeros(n_boot)
        for pick in rng.integers(0, k, size=(k, n_boot)):  # one drawn cluster per slot and replicate
            sums = np.stack([g[rng.integers(0, g.size, size=(n_boot, g.size))].sum(axis=1) for g in groups])
            total += sums[pick, np.arange(n_boot)]
            count += np.array([g.size for g in groups])[pick]
        means = total / count
    lo, hi = np.percentile(means, [2.5, 97.5])
    return (float(lo), float(hi))


def _stage_matrix(rows: list[dict], variant: str, task: str) -> tuple[list[int], np.ndarray, list[int]]:
    """Seeds, their stage flags (n, N_STAGES) and the replicate (training run) each one used."""
    rs = sorted((r for r in rows if r["variant"] == variant and r["task"] == task), key=lambda r: r["seed"])
    m = np.array([r["stages"] for r in rs], dtype=float).reshape(-1, N_STAGES)
    return [r["seed"] for r in rs], m, [int(r.get("replicate", 0)) for r in rs]


def summarise(rows: list[dict], variants: list[str], tasks: list[str]) -> dict:
    """Per cell: n, per-stage success with intervals, falls; the component ablation; paired
    differences of final-stage success (and of each component) between variants on common seeds."""
    cells = {}
    for v in variants:
        for t in tasks:
            seeds, m, runs = _stage_matrix(rows, v, t)
            if not seeds:
                continue
            cells[f"{v}/{t}"] = {
                "variant": v,
                "task": t,
                "n": len(seeds),
                "runs": len(set(runs)),
                "stage_rate": m.mean(axis=0).tolist(),
                "stage_ci": [bootstrap_ci(m[:, k], clusters=runs) for k in range(N_STAGES)],
                "fell": int(sum(r["fell"] for r in rows if r["variant"] == v and r["task"] == t)),
                # final-stage success of each training run on its own seeds: the spread the intervals carry
                "by_run": [
                    {"run": k, "n": int(np.equal(runs, k).sum()), "successes": int(m[np.equal(runs, k), -1].sum())}
                    for k in sorted(set(runs))
                ],
            }
    components = {}
    for v in variants:
        comp = {}
        for name, t, k in COMPONENTS:
            seeds, m, runs = _stage_matrix(rows, v, t)
            if seeds:
                ci = bootstrap_ci(m[:, k - 1], clusters=runs)
                comp[name] = {"rate": float(m[:, k - 1].mean()), "ci": ci, "n": len(seeds)}
        if len(comp) == len(COMPONENTS):
            comp["average"] = {"rate": float(np.mean([c["rate"] for c in comp.values()]))}
        components[v] = comp
    paired = []
    for i, a in enumerate(variants):
        for b in variants[i + 1 :]:
            for t in tasks:
                sa, ma, ra = _stage_matrix(rows, a, t)
                sb, mb, rb = _stage_matrix(rows, b, t)
                common = sorted(set(sa) & set(sb))
                if not common:
                    continue
                ia = [sa.index(s) for s in common]
                ib = [sb.index(s) for s in common]
                d = ma[ia, -1] - mb[ib, -1]
                runs = [f"{ra[i]}/{rb[j]}" for i, j in zip(ia, ib, strict=True)]  # the pair of training runs
                ci = bootstrap_ci(d, clusters=runs)
                paired.append({"a": a, "b": b, "task": t, "n": len(common), "diff": float(d.mean()), "ci": ci})
    return {"variants": variants, "tasks": tasks, "cells": cells, "components": components, "paired": paired}


# ---------------------------------------------------------------- tables and plots


def _pct(rate: float, ci=None) -> str:
    s = f"{100 * rate:.0f}"
    return s if ci is None else f"{s} [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"


def markdown(report: dict) -> str:
    out = []
    for t in report["tasks"]:
        names = STAGE_NAMES[t]
        head = " | ".join(f"S{k + 1} {n}" for k, n in enumerate(names))
        out += [f"### {t}", "", f"| variant | n | {head} | fell |"]
        out.append("|---|---|" + "---|" * N_STAGES + "---|")
        for v in report["variants"]:
            c = report["cells"].get(f"{v}/{t}")
            if c:
                stages = " | ".join(_pct(r, ci) for r, ci in zip(c["stage_rate"], c["stage_ci"], strict=True))
                n = f"{c['n']} ({c['runs']} runs)" if c.get("runs", 1) > 1 else str(c["n"])
                out.append(f"| {v} | {n} | {stages} | {c['fell']} |")
        out.append("")
        multi = [v for v in report["variants"] if report["cells"].get(f"{v}/{t}", {}).get("runs", 1) > 1]
        if multi:  # which training run the successes came from
            # run indices, not the count of runs present: a cell may lack a run (too few seeds)
            n_runs = 1 + max(b["run"] for v in multi for b in report["cells"][f"{v}/{t}"]["by_run"])
            out += [f"Final stage ({names[-1]}) per training run, successes / trials:", ""]
            out += ["| variant | " + " | ".join(f"run {k}" for k in range(n_runs)) + " |", "|---|" + "---|" * n_runs]
            for v in multi:
                by = {b["run"]: b for b in report["cells"][f"{v}/{t}"]["by_run"]}
                row = [f"{by[k]['successes']} / {by[k]['n']}" if k in by else "–" for k in range(n_runs)]
                out.append(f"| {v} | " + " | ".join(row) + " |")
            out.append("")
    cols = [c[0] for c in COMPONENTS]
    out += ["### Component ablation (success %, 95 % bootstrap CI)", ""]
    out += ["| variant | " + " | ".join(cols) + " | average |", "|---|" + "---|" * (len(cols) + 1)]
    for v, comp in report["components"].items():
        if "average" in comp:
            out.append(
                f"| {v} | "
                + " | ".join(_pct(comp[c]["rate"], comp[c]["ci"]) for c in cols)
                + f" | {_pct(comp['average']['rate'])} |"
            )
    out += ["", "### Paired differences of final-stage success (a − b, points, 95 % bootstrap CI, common seeds)", ""]
    out += ["| a | b | task | n | a − b |", "|---|---|---|---|---|"]
    for p in report["paired"]:
        out.append(f"| {p['a']} | {p['b']} | {p['task']} | {p['n']} | {_pct(p['diff'], p['ci'])} |")
    return "\n".join(out) + "\n"


def latex(report: dict) -> str:
    """The paper's stage-success table: one block of rows per task, stages S1–S5 as columns."""
    lines = [
        r"\begin{tabular}{ll" + "c" * N_STAGES + "}",
        r"\toprule",
        r"Task & Method & " + " & ".join(f"S{k + 1}" for k in range(N_STAGES)) + r" \\",
        r"\midrule",
    ]
    for t in report["tasks"]:
        for v in report["variants"]:
            c = report["cells"].get(f"{v}/{t}")
            if c:
                cells = " & ".join(
                    f"{100 * r:.0f}\\,[{100 * ci[0]:.0f},{100 * ci[1]:.0f}]"
                    for r, ci in zip(c["stage_rate"], c["stage_ci"], strict=True)
                )
                lines.append(f"{t.replace('_', ' ')} & {v.replace('_', r'\_')} & {cells} \\\\")
        lines.append(r"\midrule")
    lines[-1] = r"\bottomrule"
    lines.append(r"\end{tabular}")
    return "\n".join(lines) + "\n"


def plot_funnel(report: dict, path: str | Path) -> Path:
    """Stage funnel: success rate at each stage per variant, one panel per task, 95 % CI bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = report["tasks"]
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    for ax, t in zip(axes[0], tasks, strict=True):
        for v in report["variants"]:
            c = report["cells"].get(f"{v}/{t}")
            if not c:
                continue
            r = 100 * np.array(c["stage_rate"])
            ci = 100 * np.array(c["stage_ci"])
            x = np.arange(1, N_STAGES + 1)
            ax.errorbar(x, r, yerr=[r - ci[:, 0], ci[:, 1] - r], marker="o", capsize=3, label=f"{v} (n={c['n']})")
        ax.set_xticks(range(1, N_STAGES + 1), [f"S{k}\n{n}" for k, n in enumerate(STAGE_NAMES[t], 1)], fontsize=7)
        ax.set_ylim(-5, 105)
        ax.set_ylabel("trials reaching the stage (%)")
        ax.set_title(t)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def quality_points(rows: list[dict], task: str) -> dict[str, list[tuple[float, float, tuple[float, float], int]]]:
    """The estimate-quality sweep of one task: {"noise": [(K, final-stage rate, CI, n)], "delay": [(ms, …)]};
    delay 0 is the ×0 noise point (the undelayed ground truth)."""
    pts: dict[str, list] = {"noise": [], "delay": []}
    for v, spec in QUALITY_VARIANTS.items():
        rs = [r for r in rows if r["variant"] == v and r["task"] == task]
        if not rs:
            continue
        final = np.array([r["stages"][-1] for r in rs], float)
        k, delay_s = spec["degraded"]
        ci = bootstrap_ci(final, clusters=[r.get("replicate", 0) for r in rs])
        point = (float(final.mean()), ci, int(final.size))
        if delay_s == 0:
            pts["noise"].append((k, *point))
            if k == 0:
                pts["delay"].append((0.0, *point))
        else:
            pts["delay"].append((1e3 * delay_s, *point))
    return {key: sorted(v) for key, v in pts.items()}


def quality_markdown(rows: list[dict], tasks: list[str]) -> str:
    out = ["| task | sweep | value | n | final-stage success % [95 % CI] |", "|---|---|---|---|---|"]
    for t in tasks:
        for key, unit in (("noise", "× HSR-Force error"), ("delay", "ms")):
            for x, rate, ci, n in quality_points(rows, t)[key]:
                out.append(f"| {t} | {key} | {x:g} {unit} | {n} | {_pct(rate, ci)} |")
    return "\n".join(out) + "\n"


def plot_quality(rows: list[dict], tasks: list[str], path: str | Path) -> Path:
    """Final-stage success against the noise multiple and against the delay, one line per task, 95 % CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.4))
    for ax, key, label in (
        (axes[0], "noise", "noise (× HSR-Force's measured error)"),
        (axes[1], "delay", "delay (ms)"),
    ):
        for t in tasks:
            pts = quality_points(rows, t)[key]
            if not pts:
                continue
            x = np.array([p[0] for p in pts])
            r = 100 * np.array([p[1] for p in pts])
            ci = 100 * np.array([p[2] for p in pts])
            ax.errorbar(x, r, yerr=[r - ci[:, 0], ci[:, 1] - r], marker="o", capsize=3, label=f"{t} (n={pts[0][3]})")
        ax.set_xlabel(label)
        ax.set_ylabel("final-stage success (%)")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
