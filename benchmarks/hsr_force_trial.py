"""One HSR-Force design trial on a profile's validation split (never its test split): train HSR-Force
alone on the protocol's training split with one setting, then its validation row (docs/estimation.md,
"Round 2"; the other methods do not depend on HSR-Force's settings).

python benchmarks/hsr_force_trial.py --data ROOT/est --extra ROOT/est_more --seed 0 --mask-after 3 \
    --out TRIALS/mask3_s0 [--json TRIALS/mask3_s0.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fwbc.estimation import pipeline
from fwbc.estimation.hsr_force import HSRForceConfig, train_hsr_force
from fwbc.eval.report import add_json_arg, write_figures

COLUMNS = (
    "force_mae_zero_load_n",
    "tau_mae_all_free_nm",
    "tau_r90_static_nm",
    "tau_r90_dynamic_nm",
    "touch_auc",
    "door_phase_auc",
    "known_load_episode_mae_static_n",
    "known_load_episode_mae_dynamic_n",
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="the protocol's training folders (ROOT/est)")
    ap.add_argument("--extra", nargs="*", default=[], help="training-only folders (ROOT/est_more)")
    ap.add_argument("--out", required=True, help="the trial's checkpoint folder (reused if it holds one)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--heldout", type=int, default=10, help="the validation split: the last N per kind")
    ap.add_argument("--steps-scale", type=float, default=2.0)
    ap.add_argument("--hidden", type=int, default=HSRForceConfig.hidden)
    ap.add_argument("--mask-after", type=int, default=HSRForceConfig.train_mask_after_ticks)
    add_json_arg(ap, "TRIALS/mask3_s0.json")
    a = ap.parse_args()
    out = Path(a.out)
    ck = out / "hsr_force" / f"seed{a.seed}"
    if not (ck / "config.json").exists():
        fit_paths, gate_paths = pipeline.hsr_force_paths(pipeline.training_split(a.data, a.heldout, a.extra))
        cfg = HSRForceConfig(
            seed=a.seed,
            hidden=a.hidden,
            train_mask_after_ticks=a.mask_after,
            steps=int(HSRForceConfig.steps * a.steps_scale),
        )
        train_hsr_force(fit_paths, gate_paths, cfg).save(ck)
    res = pipeline.evaluate(a.data, out, a.heldout, bootstrap=0, progress=False)
    row = {k: res["table"]["HSR-Force (dual + gate)"][k][0] for k in COLUMNS}
    for k, v in row.items():
        print(f"{k}: {v:.3f}")
    write_figures(a.json, {"settings": vars(a), "hsr_force_dual_gate_validation": row})


if __name__ == "__main__":
    main()
