"""HSR-Force's gate settings (z_lo quantile, z_hi factor) on validation recordings — the design
check behind the shipped default (0.95 / 1.6, docs/estimation.md "Gate settings").

The shipped experts are kept; for each setting the gate is refitted (`fit_gate`) on the free-motion
frames of gate-fit recordings (excitation + touch) and scored on other validation recordings:
Touch AUC, Door-phase AUC, zero-load Force MAE, dynamic τ R90 and the known-load static Episode
MAE. Every recording is on validation seeds (31600–31605; never a test seed), recorded here once
(`--resume`) without cameras on the `default` profile.

    python benchmarks/gate_sweep.py [--root fwbc_out/gate_sweep] [--episodes 8] [--json docs/estimator/gate_sweep.json]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
from pathlib import Path

from tqdm import tqdm

from fwbc.data.checkpoint import shipped
from fwbc.data.collect import list_episodes
from fwbc.data.stream import read_stream
from fwbc.estimation.features import free_motion_mask
from fwbc.estimation.hsr_force import HSRForce, fit_gate
from fwbc.estimation.metrics import ForceAdapter, aggregate, episode_metrics
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.collect import collect

FIT = {"excite": 31600, "touch": 31601}
EVAL = {"touch": 31602, "excite": 31603, "door": 31604, "calib": 31605}
SETTINGS = [(0.95, 1.6), (0.95, 1.3), (0.90, 1.3), (0.90, 1.6), (0.99, 1.6)]
COLUMNS = (
    "touch_auc",
    "door_phase_auc",
    "force_mae_zero_load_n",
    "tau_r90_dynamic_nm",
    "known_load_episode_mae_static_n",
)


def record(task: str, n: int, seed: int, out: Path) -> list[Path]:
    """n recordings without cameras (kept: a rerun reuses them), their stream paths."""
    collect(out, task=task, episodes=n, seed=seed, cameras=False, export=False, resume=True)
    return [p for p, _ in list_episodes(out)][:n]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default="fwbc_out/gate_sweep")
    ap.add_argument("--episodes", type=int, default=8, help="per kind (door: half)")
    add_json_arg(ap, "docs/estimator/gate_sweep.json")
    a = ap.parse_args()
    root = Path(a.root)
    n = {"door": max(1, a.episodes // 2)}
    fit_paths = [p for k, s in FIT.items() for p in record(k, a.episodes, s, root / f"fit_{k}")]
    eval_paths = {k: record(k, n.get(k, a.episodes), s, root / f"eval_{k}") for k, s in EVAL.items()}

    base = HSRForce.load(shipped("hsr_force"))
    fit_eps = []
    for p in fit_paths:
        st = read_stream(p)
        fit_eps.append({"stream": st, "tau": st["arm_tau_meas"], "mask": free_motion_mask(st)})
    # the experts do not depend on the gate: run them once per evaluation recording
    evals = [(k, st, base.experts(st)) for k, ps in eval_paths.items() for st in map(read_stream, ps)]
    adapter = ForceAdapter()
    rows = []
    for q, f in tqdm(SETTINGS, desc="gate settings", unit="setting"):
        est = copy.deepcopy(base)
        fit_gate(est, fit_eps, dataclasses.replace(est.cfg, gate_quantile=q, gate_hi_factor=f))
        per = []
        for kind, st, (th, ts) in evals:
            tau, _ = est.combine(st["arm_tau_meas"], th, ts, st["arm_dq"])
            per.append(episode_metrics(kind, st, tau, adapter.force_n(st["arm_q"], tau)))
        agg = aggregate(per)
        rows.append({"z_lo_quantile": q, "z_hi_factor": f, **{c: round(float(agg[c]), 4) for c in COLUMNS}})
    lines = [
        "| z_lo quantile / z_hi factor | Touch AUC | Door-phase AUC | Force MAE (N) | τ R90 dyn (N·m) "
        "| Episode MAE stat (N) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['z_lo_quantile']:.2f} / {r['z_hi_factor']:.1f} | "
            + " | ".join(f"{r[c]:.3f}" for c in COLUMNS)
            + " |"
        )
    table = "\n".join(lines)
    print(table)
    if a.json:
        res = {
            "fit_seeds": FIT,
            "eval_seeds": EVAL,
            "eval_episodes": {k: len(v) for k, v in eval_paths.items()},
            "rows": rows,
        }
        write_figures(a.json, res)
        Path(a.json).with_suffix(".md").write_text(table + "\n")


if __name__ == "__main__":
    main()
