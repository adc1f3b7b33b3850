"""The CPU training recipe of docs/policy.md as one resumable command per force source (issue 14).

    python benchmarks/policy_recipe.py --root ROOT --data-only [--workers 2]      # the demonstrations, once
    python benchmarks/policy_recipe.py --root ROOT --force none|estimated|gt [--rounds 1]

Stages, each skipped when its output is complete (a killed run continues where it stopped):
1. demonstrations (shared by every variant): `fwbc collect --mix force --episodes 120 --seed 60
   --image-px 64` into ROOT/data;
2. base: `fwbc policy train --preset small` 8000 steps, batch 16, EMA 0.999, in memory, the previous
   base command hidden from the state (recipe 2) → ROOT/FORCE/base;
   (`--base small_FORCE_base` starts from the shipped base checkpoint instead: the same weights this
   stage gave, `docs/policy.md`);
3. DAgger round r (1..R): the last checkpoint drives while the scripted operator labels —
   door with closer 30 episodes (seed 60 + r) and wiping 15 episodes (seed 70 + r) capped at
   `--wipe-seconds` (a stalled policy would otherwise fill the round with one state) — then 2000
   steps from the last checkpoint on the demonstrations + every round's folders → ROOT/FORCE/round{r};
4. with `--aggregate`: after the last round, a model retrained from scratch on the demonstrations +
   every round's folders for the base's budget (8000 steps) → ROOT/FORCE/agg{R} (fine-tuning a
   checkpoint for 2000 steps on the growing aggregate made every second round worse, docs/policy.md);
   `--demo-sets K` adds K - 1 more sets of 120 demonstrations (seeds 160, 260, …; ROOT/data2, …) to
   this stage only (→ ROOT/FORCE/agg{R}_d{K}; the rounds are driven by the one-set lineage); the last
   round's own fine-tune is then not trained (nothing drives with it);
   `--drivers aggregate` (implies `--aggregate`): round r > 1 is driven by agg{r-1}, retrained from
   scratch on the demonstrations + rounds 1..r-1 (→ ROOT/FORCE/agg{r-1}, its folders
   dagger{r}_{task}_agg{r-1}), instead of by round r-1's fine-tune; no fine-tunes are trained;
5. closed-loop validation of every checkpoint on validation seeds 33000–33008 (door with closer,
   wiping; never test seeds) with the variant that uses this force source (`none` → `pi05`,
   `estimated` → `fwbc`, `gt` → `fwbc_gt`) → ROOT/FORCE/val_{stage}/; a summary table in
   ROOT/FORCE/recipe.json.

`--augment SPEC` (e.g. `shift=4`, fwbc.policy.augment) and `--train-seed N` apply to every training
stage and tag its name (`agg1_aug`, `base_s1`); a DAgger folder carries the tag of the checkpoint that
drove it (none for a shipped `--base`), so variants of the training share what they can.

Every variant gets the same data, seeds, steps and round plan. Run variants side by side on
separate cores (`taskset -c N`, `OMP_NUM_THREADS=1`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fwbc.cli import main as fwbc
from fwbc.data.checkpoint import SHIPPED, shipped
from fwbc.data.collect import read_manifest

BASE_EPISODES, BASE_SEED, IMAGE_PX = 120, 60, 64
BASE_STEPS, ROUND_STEPS = 8000, 2000
DAGGER_EPISODES = {"door": 30, "wipe": 15}
STATE_DROP = "base_nom_prev_vx,base_nom_prev_vy,base_nom_prev_wz"
VALIDATION_SEEDS = "33000-33008"
VARIANT = {"none": "pi05", "estimated": "fwbc", "gt": "fwbc_gt"}


def run(args: list[str]) -> None:
    print("+ fwbc " + " ".join(args), flush=True)
    rc = fwbc(args)
    if rc != 0:
        raise SystemExit(f"fwbc {args[0]} failed ({rc})")


def collected(folder: Path, n: int) -> bool:
    return len(read_manifest(folder)) >= n and (folder / "lerobot" / "meta" / "info.json").exists()


def collect(folder: Path, n: int, args: list[str]) -> None:
    if not collected(folder, n):
        run(["collect", *args, "--episodes", str(n), "--image-px", str(IMAGE_PX), "--out", str(folder), "--resume"])


def trained_steps(run_dir: Path) -> int:
    f = run_dir / "last" / "training_state" / "training_step.json"
    return int(json.loads(f.read_text())["step"]) if f.exists() else 0


def train(
    run_dir: Path,
    force: str,
    data: Path,
    steps: int,
    extra: list[Path],
    pretrained: Path | None,
    more: list[str] | None = None,
) -> None:
    if trained_steps(run_dir) >= steps:
        return
    args = ["policy", "train", "--preset", "small", "--force", force, "--data", str(data), "--out", str(run_dir)]
    args += ["--steps", str(steps), "--batch", "16", "--ema-decay", "0.999", "--in-memory", *(more or [])]
    args += ["--state-drop", STATE_DROP, "--save-every", "500"]
    if extra:
        args += ["--extra-data", *map(str, extra)]
    if pretrained is not None:
        args += ["--pretrained", str(pretrained)]
    if (run_dir / "last").exists():
        args.append("--resume")
    run(args)


def weights(stage: Path) -> Path:
    """A stage's checkpoint: its run's last weights, or a shipped checkpoint's folder as it is."""
    return stage if (stage / "model.safetensors").exists() else stage / "last" / "pretrained_model"


def validate(
    run_dir: Path, force: str, out: Path, smoke: bool = False, execution: list[str] | None = None, workers: int = 1
) -> dict:
    variant = VARIANT[force]
    seeds = "33000" if smoke else VALIDATION_SEEDS
    run(
        ["bench", "success", "--variants", variant, "--tasks", "door,wipe", "--seeds", seeds]
        + (["--max-seconds", "3"] if smoke else [])
        + (execution or [])
        + ["--policies", f"{force}={weights(run_dir)}", "--out", str(out)]
        + ["--no-videos", "--resume", "--quiet", "--workers", str(workers)]
    )
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines() if line.strip()]
    summary = {}
    for task in ("door", "wipe"):
        rs = [r for r in rows if r["task"] == task and r["variant"] == variant]
        summary[task] = {
            "n": len(rs),
            "stage_at_least": [round(sum(r["stage"] >= k for r in rs) / max(len(rs), 1), 3) for k in range(1, 6)],
            "fell": sum(bool(r.get("fell")) for r in rs),
        }
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", required=True)
    ap.add_argument("--force", choices=sorted(VARIANT))
    ap.add_argument("--data-only", action="store_true", help="collect the demonstrations and stop")
    ap.add_argument("--workers", type=int, default=1, help="processes for --data-only collection and for validation")
    ap.add_argument("--rounds", type=int, default=1, help="DAgger rounds")
    ap.add_argument("--wipe-seconds", type=float, default=40.0, help="cap of a DAgger wiping episode")
    ap.add_argument("--no-validation", action="store_true")
    ap.add_argument("--base", default="", help="start the rounds from this checkpoint (shipped name or folder)")
    ap.add_argument("--smoke", action="store_true", help="every stage at a toy size (checks the pipeline)")
    ap.add_argument("--aggregate", action="store_true", help="after the rounds, retrain from scratch on all data")
    ap.add_argument("--demo-sets", type=int, default=1, help="sets of 120 demonstrations for --aggregate")
    ap.add_argument("--noise-scale", type=float, default=None, help="validation: sampling noise scale")
    ap.add_argument("--n-action-steps", type=int, default=None, help="validation: actions executed per chunk")
    ap.add_argument("--validate", default="", help="only these stages, e.g. round1,round2 (default: every stage)")
    ap.add_argument("--augment", default="", help="training image augmentation (stages tagged _aug), e.g. shift=4")
    ap.add_argument("--train-seed", type=int, default=0, help="training seed (stages tagged _sN when not 0)")
    ap.add_argument(
        "--drivers",
        choices=["finetune", "aggregate"],
        default="finetune",
        help="what drives round r > 1: the 2000-step fine-tune of round r-1, or agg{r-1} retrained from scratch",
    )
    a = ap.parse_args()
    if a.drivers == "aggregate":
        a.aggregate = True
    global BASE_EPISODES, BASE_STEPS, ROUND_STEPS, DAGGER_EPISODES
    if a.smoke:
        BASE_EPISODES, BASE_STEPS, ROUND_STEPS, DAGGER_EPISODES = 6, 3, 2, {"door": 2, "wipe": 2}
        a.wipe_seconds = 3.0
    root = Path(a.root)
    data = root / "data"
    cap = ["--max-seconds", "3"] if a.smoke else []
    if a.data_only or not collected(data, BASE_EPISODES):
        collect(data, BASE_EPISODES, ["--mix", "force", "--seed", str(BASE_SEED), "--workers", str(a.workers), *cap])
    more_demos = [root / f"data{k + 1}" for k in range(1, a.demo_sets)]
    for k, folder in enumerate(more_demos, start=1):
        if a.data_only or a.aggregate:
            seed = str(BASE_SEED + 100 * k)
            collect(folder, BASE_EPISODES, ["--mix", "force", "--seed", seed, "--workers", str(a.workers), *cap])
    if a.data_only:
        return
    if a.force is None:
        ap.error("--force is required (or --data-only)")
    home = root / a.force
    recipe = home / "recipe.json"  # earlier runs' stages are kept (a run may validate only some)
    old = json.loads(recipe.read_text()) if recipe.exists() else {}
    meta_keys = ("force", "variant", "seeds")
    summary: dict = {k: v for k, v in old.items() if k not in meta_keys}

    execution, suffix = [], ""  # inference settings of the validation (default: the checkpoint's own)
    if a.noise_scale is not None:
        execution += ["--noise-scale", str(a.noise_scale)]
        suffix += f"_noise{a.noise_scale:g}"
    if a.n_action_steps is not None:
        execution += ["--n-action-steps", str(a.n_action_steps)]
        suffix += f"_n{a.n_action_steps}"

    def stage(name: str) -> None:  # validate each checkpoint as soon as it exists
        if not a.no_validation and (not a.validate or name in a.validate.split(",")):
            key = name + suffix
            summary[key] = validate(home / name, a.force, home / f"val_{key}", a.smoke, execution, a.workers)
            print(key, json.dumps(summary[key]), flush=True)
            if recipe.exists():  # stages another run (e.g. on the other core) validated meanwhile
                latest = json.loads(recipe.read_text())
                summary.update({k: v for k, v in latest.items() if k not in summary and k not in meta_keys})
            recipe.write_text(
                json.dumps(
                    {
                        "force": a.force,
                        "variant": VARIANT[a.force],
                        "seeds": "33000" if a.smoke else VALIDATION_SEEDS,
                        **summary,
                    },
                    indent=2,
                )
            )

    # a trained stage's name carries its training settings; a DAgger folder carries its driver's
    tag = ("_aug" if a.augment else "") + (f"_s{a.train_seed}" if a.train_seed else "")
    more = (["--augment", a.augment] if a.augment else []) + ["--seed", str(a.train_seed)]
    rounds: list[Path] = []
    if a.base:  # a shipped base (e.g. small_estimated_base) instead of training one
        prev, driver = (shipped(a.base) if a.base in SHIPPED else Path(a.base)), ""
    else:
        train(home / f"base{tag}", a.force, data, BASE_STEPS, [], None, more)
        stage(f"base{tag}")
        prev, driver = home / f"base{tag}", tag
    for r in range(1, a.rounds + 1):
        door, wipe = home / f"dagger{r}_door{driver}", home / f"dagger{r}_wipe{driver}"
        dagger = ["--dagger", str(weights(prev))]
        door_cap = ["--max-seconds", "3"] if a.smoke else []
        collect(door, DAGGER_EPISODES["door"], ["--task", "door", "--seed", str(60 + r), *dagger, *door_cap])
        collect(
            wipe,
            DAGGER_EPISODES["wipe"],
            ["--task", "wipe", "--seed", str(70 + r), "--max-seconds", str(a.wipe_seconds), *dagger],
        )
        rounds += [door, wipe]
        if a.aggregate and r == a.rounds:  # the last round's data goes to the aggregate only
            break
        if a.drivers == "aggregate":  # the next round is driven by a model retrained on everything so far
            name = f"agg{r}{tag}"
            train(home / name, a.force, data, BASE_STEPS, rounds, None, more)
            stage(name)
            prev, driver = home / name, f"_agg{r}{tag}"
            continue
        train(home / f"round{r}{tag}", a.force, data, ROUND_STEPS, rounds, weights(prev), more)
        stage(f"round{r}{tag}")
        prev, driver = home / f"round{r}{tag}", tag
    if a.aggregate and rounds:
        agg = f"agg{a.rounds}" + (f"_d{a.demo_sets}" if more_demos else "") + tag
        train(home / agg, a.force, data, BASE_STEPS, more_demos + rounds, None, more)
        stage(agg)


if __name__ == "__main__":
    main()
