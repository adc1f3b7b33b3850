"""Where a learned policy's door trials stop before Manipulate: one closed-loop rollout per seed with
the task state read at 20 Hz (the fingers, the lever, the hand against the operator's grasp pose),
and every gripper close sorted by what was between the pads.

A close is the gripper command dropping below 1 mm. The finger stroke one second later (or just
before the gripper reopened, if sooner) says what the pads hold: `BAR_IN_PADS_M` (the bar, 2 cm
thick, stops each finger near 1 cm; 4 cm is open) — the handle; below it — air. A trial that never
reached Manipulate is then, from its closes within 12 cm of the operator's grasp pose, "closed on
air" (none held the bar), "grasp lost" (one held it; the stage did not come) or "no close at the
handle". Before session 21 the Grasp stage was credited on any instant with both pads touching the
bar, so closed fingers brushing it counted as a grasp; this script found that (docs/policy.md), and
`fwbc.sim.tasks.base.grasped` now requires the bar between the pads.
Run: python benchmarks/door_grasp_probe.py --policy P --seeds 33000-33011 --out DIR [--json OUT]"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.eval.operator_bench import parse_seeds
from fwbc.eval.report import add_json_arg, write_figures
from fwbc.robot.description import EE_SITE
from fwbc.runtime.episode import rollout
from fwbc.sim.tasks.base import grasped
from fwbc.teleop.door import DoorOperator

CLOSED_CMD_M = 0.001  # gripper command (one finger's stroke) below this: a close
BAR_IN_PADS_M = (0.005, 0.03)  # one finger's stroke with the handle's bar between the pads
NEAR_HANDLE_CM = 12.0  # a close this near the grasp pose was meant for the handle
PROBE_EVERY_TICKS = 10  # 20 Hz


class TaskProbe:
    """Loop subscriber: the door's state and the fingers every `PROBE_EVERY_TICKS` ticks."""

    def __init__(self) -> None:
        self.rows: list[dict] = []

    def on_episode_start(self, loop) -> None:
        self.task = loop.task

    def on_tick(self, d) -> None:
        if d.k % PROBE_EVERY_TICKS:
            return
        task, sim = self.task, self.task.sim
        lever, door = task.lever_angle(), task.door_angle()
        grasp_w = DoorOperator.grasp_point_world(task, lever, door)
        hand_w = sim.data.site_xpos[sim.model.site(EE_SITE).id]
        self.rows.append(
            {
                "t_s": d.t_s,
                "stage": int(d.stage),
                "lever_rad": lever,
                "held": bool(grasped(sim, task.handle_geoms)),
                "finger_m": float(np.asarray(d.sample.gripper_q).ravel()[0]),
                "finger_cmd_m": float(d.command.cmd.gripper_q_target),
                "hand_from_grasp_m": (hand_w - grasp_w).tolist(),
            }
        )

    def on_episode_end(self, loop, result) -> None:
        pass


def closes(rows: list[dict]) -> list[dict]:
    """Every close, with the hand's offset from the grasp pose then and the finger stroke 1 s later."""
    per_s = round(1 / (rows[1]["t_s"] - rows[0]["t_s"])) if len(rows) > 1 else 1
    out = []
    for i in range(1, len(rows)):
        if rows[i]["finger_cmd_m"] < CLOSED_CMD_M <= rows[i - 1]["finger_cmd_m"]:
            reopen = next((j for j in range(i, len(rows)) if rows[j]["finger_cmd_m"] >= CLOSED_CMD_M), None)
            last = min(i + per_s, len(rows) - 1, (reopen - 1) if reopen is not None else len(rows))
            finger = rows[max(last, i)]["finger_m"]
            out.append(
                {
                    "t_s": rows[i]["t_s"],
                    "hand_from_grasp_cm": float(np.linalg.norm(rows[i]["hand_from_grasp_m"]) * 100),
                    "hand_from_grasp_xyz_cm": [100 * v for v in rows[i]["hand_from_grasp_m"]],
                    "finger_closed_m": finger,
                    "bar_in_pads": bool(BAR_IN_PADS_M[0] <= finger <= BAR_IN_PADS_M[1]),
                    "reopened_after_s": None if reopen is None else rows[reopen]["t_s"] - rows[i]["t_s"],
                }
            )
    return out


def outcome(stage: int, cl: list[dict]) -> str:
    """Why a trial did or did not reach Manipulate, read from its closes near the handle (not from
    the Grasp stage, which counted brushes before session 21)."""
    if stage >= 3:
        return "reached Manipulate"
    if stage < 1:
        return "before Approach"
    near = [c for c in cl if c["hand_from_grasp_cm"] <= NEAR_HANDLE_CM]
    if not near:
        return "no close at the handle"
    return "grasp lost" if any(c["bar_in_pads"] for c in near) else "closed on air"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True)
    ap.add_argument("--seeds", default="33000-33011", help="validation seeds (31000–33999), A-B or A,B,C")
    ap.add_argument("--out", required=True, help="the rollouts' streams and frames")
    ap.add_argument("--compensation", default="off", choices=["off", "on", "gt"])
    ap.add_argument("--latency-ms", type=float, default=70.0)
    ap.add_argument("--noise-scale", type=float, default=0.0)
    ap.add_argument("--n-action-steps", type=int, default=15)
    add_json_arg(ap, "docs/policy/validation/door_grasp_probe_PolicyName.json")
    a = ap.parse_args()
    trials = []
    for seed in tqdm(parse_seeds(a.seeds), desc="door grasp probe", unit="trial"):
        probe = TaskProbe()
        r = rollout(
            a.policy,
            "door",
            seed,
            Path(a.out) / f"seed{seed}",
            compensation=a.compensation,
            latency_ms=a.latency_ms,
            noise_scale=a.noise_scale,
            n_action_steps=a.n_action_steps,
            subscribers=[probe],
        )
        cl = closes(probe.rows)
        cols = {k: np.array([row[k] for row in probe.rows]) for k in probe.rows[0]}
        np.savez_compressed(Path(a.out) / f"seed{seed}" / "probe_rows.npz", **cols)  # to re-read without a rerun
        trials.append(
            {
                "seed": seed,
                "stage": r["stage"],
                "fell": r["fell"],
                "outcome": outcome(r["stage"], cl),
                "closes": cl,
                "held_s": sum(row["held"] for row in probe.rows) * PROBE_EVERY_TICKS / 200.0,
                "max_lever_rad": max(row["lever_rad"] for row in probe.rows),
            }
        )
        first = "no close"
        if cl:
            first = f"first close {cl[0]['hand_from_grasp_cm']:.1f} cm off"
            first += f", finger {cl[0]['finger_closed_m'] * 1000:.1f} mm closed"
        fell = " (fell)" if r["fell"] else ""
        tqdm.write(f"seed {seed}: stage {r['stage']}{fell}, {trials[-1]['outcome']}; {first}")
    counts: dict[str, int] = {}
    for t in trials:
        counts[t["outcome"]] = counts.get(t["outcome"], 0) + 1
    print(f"{a.policy}: {len(trials)} trials: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    settings = {k: getattr(a, k) for k in ("compensation", "latency_ms", "noise_scale", "n_action_steps")}
    write_figures(a.json, {"policy": a.policy, "settings": settings, "outcomes": counts, "trials": trials})


if __name__ == "__main__":
    main()
