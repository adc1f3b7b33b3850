"""The estimator table for a sim profile, by the protocol of docs/estimation.md ("Protocol"), resumable
step by step (a step whose output exists is skipped; re-run the same line after an interruption):

1. record, with `fwbc collect --sim-profile P --no-cameras`: training folders of each kind (their
   last `--validation` episodes are the validation split), extra excitation (training only), and a
   test folder per kind on seeds never used before (51–54);
2. train every method on the training split (`fwbc estimator train`, same data and seeds for all);
3. the table on the validation split (for design decisions) → OUT/validation/;
4. with `--test`: the table on the test folders, once → OUT/test/ (a second run refuses to overwrite).
   A later design round records a fresh test split of its own: `--test-seeds 81,82,83,84 --test-name test2`
   (recordings in ROOT/test2, the table in OUT/test2).

python benchmarks/estimator_profiles.py --profile hard --root /work/p17/hard --out docs/estimator/hard \
    [--episodes 50] [--validation 10] [--test-episodes 20] [--seeds 0,1,2] [--test]
    [--test-seeds 51,52,53,54 --test-name test]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from fwbc.cli import main as fwbc  # noqa: E402

TRAIN_SEEDS = {"excite": 11, "touch": 12, "calib": 13, "door": 14}  # as every earlier table
EXTRA_EXCITE_SEED = 17
TEST_SEEDS = {"excite": 51, "touch": 52, "calib": 53, "door": 54}  # fresh: never recorded before this protocol
# used test splits, per profile: default 51–54 (session 16), 81–84 (session 20); hard 51–54, 81–84 (session 21)
# HSR-Force's training mask after a labelled contact, per profile, each chosen on its own validation split
# among 0 / 3 / 10 ticks (docs/estimation.md, "Round 2"): it has to cover the profile's sensing latency
# (default: none; hard: 1–2 ticks), or contact frames enter the free-motion loss.
MASK_AFTER_TICKS = {"default": 0, "hard": 3}


def collect(task: str, n: int, seed: int, out: Path, profile: str) -> None:
    args = ["collect", "--task", task, "--episodes", str(n), "--seed", str(seed), "--out", str(out)]
    rc = fwbc([*args, "--no-cameras", "--no-lerobot", "--sim-profile", profile, "--resume"])
    if rc != 0:
        raise SystemExit(f"collect {task} failed ({rc})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", required=True)
    ap.add_argument("--root", required=True, help="where the recordings and checkpoints go")
    ap.add_argument("--out", required=True, help="tables and plots (docs/estimator/PROFILE)")
    ap.add_argument("--episodes", type=int, default=50, help="per kind, training + validation")
    ap.add_argument("--extra-excite", type=int, default=50)
    ap.add_argument("--validation", type=int, default=10, help="the last N of each training folder")
    ap.add_argument("--test-episodes", type=int, default=20)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--steps-scale", type=float, default=2.0)
    ap.add_argument("--test", action="store_true", help="also the one table on the test folders")
    ap.add_argument("--test-seeds", default=None, help="excite,touch,calib,door seeds of the test split (51–54)")
    ap.add_argument("--test-name", default="test", help="folder name of the test recordings and table")
    ap.add_argument("--mask-after-ticks", type=int, default=None, help="HSR-Force (default: MASK_AFTER_TICKS[profile])")
    a = ap.parse_args()
    root, out = Path(a.root), Path(a.out)
    test_seeds = dict(TEST_SEEDS)
    if a.test_seeds:
        vals = [int(v) for v in a.test_seeds.split(",")]
        used = {*TRAIN_SEEDS.values(), EXTRA_EXCITE_SEED}
        if len(vals) != len(TEST_SEEDS) or used.intersection(vals):
            raise SystemExit(f"--test-seeds: four seeds (excite,touch,calib,door), none of {sorted(used)}; got {vals}")
        test_seeds = dict(zip(TEST_SEEDS, vals, strict=True))
    for kind, seed in TRAIN_SEEDS.items():
        collect(kind, a.episodes, seed, root / "est" / kind, a.profile)
    collect("excite", a.extra_excite, EXTRA_EXCITE_SEED, root / "est_more" / "excite", a.profile)
    test_rec = root / a.test_name
    for kind, seed in test_seeds.items():
        collect(kind, a.test_episodes, seed, test_rec / kind, a.profile)
    ck = root / "ck"
    mask = a.mask_after_ticks if a.mask_after_ticks is not None else MASK_AFTER_TICKS.get(a.profile)
    if not (ck / "split.json").exists():
        train = ["estimator", "train", "--data", str(root / "est"), "--extra-train", str(root / "est_more")]
        fwbc(
            [
                *train,
                "--out",
                str(ck),
                "--seeds",
                a.seeds,
                "--steps-scale",
                str(a.steps_scale),
                "--heldout",
                str(a.validation),
                *(["--mask-after-ticks", str(mask)] if mask is not None else []),
            ]
        )
    common = [
        "estimator",
        "eval",
        "--data",
        str(root / "est"),
        "--checkpoints",
        str(ck),
        "--heldout",
        str(a.validation),
    ]
    if not (out / "validation" / "estimator_table.json").exists():
        fwbc([*common, "--out", str(out / "validation")])
    if a.test:
        if (out / a.test_name / "estimator_table.json").exists():
            raise SystemExit(f"{out / a.test_name} exists: the test split is evaluated once")
        fwbc([*common, "--test", str(test_rec), "--out", str(out / a.test_name)])


if __name__ == "__main__":
    main()
