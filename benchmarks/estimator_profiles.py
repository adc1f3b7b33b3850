"""The estimator table for a sim profile, by the protocol of docs/estimation.md ("Protocol"), resumable
step by step (a step whose output exists is skipped; re-run the same line after an interruption):

1. record, with `fwbc collect --sim-profile P --no-cameras`: training folders of each kind (their
   last `--validation` episodes are the validation split), extra excitation (training only), and a
   test folder per kind on seeds never used before (51–54);
2. train every method on the training split (`fwbc estimator train`, same data and seeds for all);
3. the table on the validation split (for design decisions) → OUT/validation/;
4. with `--test`: the table on the test folders, once → OUT/test/ (a second run refuses to overwrite).

python benchmarks/estimator_profiles.py --profile hard --root /work/p17/hard --out docs/estimator/hard \
    [--episodes 50] [--validation 10] [--test-episodes 20] [--seeds 0,1,2] [--test]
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
    a = ap.parse_args()
    root, out = Path(a.root), Path(a.out)
    for kind, seed in TRAIN_SEEDS.items():
        collect(kind, a.episodes, seed, root / "est" / kind, a.profile)
    collect("excite", a.extra_excite, EXTRA_EXCITE_SEED, root / "est_more" / "excite", a.profile)
    for kind, seed in TEST_SEEDS.items():
        collect(kind, a.test_episodes, seed, root / "test" / kind, a.profile)
    ck = root / "ck"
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
        if (out / "test" / "estimator_table.json").exists():
            raise SystemExit(f"{out / 'test'} exists: the test split is evaluated once")
        fwbc([*common, "--test", str(root / "test"), "--out", str(out / "test")])


if __name__ == "__main__":
    main()
