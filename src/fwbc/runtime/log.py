"""The episode log: a loop subscriber that writes every episode in the collected-data format
(docs/dataset.md) — the 200 Hz stream (with the live estimator and compensation outputs of every
tick) and the 15 Hz frames — plus, for a policy, the chunks it returned and when they applied.
Any rollout can thus be replayed, re-estimated and plotted like a demonstration.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from fwbc.control.action import executed_action
from fwbc.data.stream import StreamWriter, atomic_savez
from fwbc.robot.interface import POLICY_HZ


def stream_row(d, world, episode: int, phase: str, payload_kg: float) -> dict:
    """One row of the 200 Hz stream for tick `d` (DESIGN.md §3 columns + our extensions). Every
    proprioceptive column is what the live sample held (no later value of the robot's state)."""
    s, gt = d.sample, d.gt
    row = {
        "t_s": s.t_s,
        "episode": episode,
        "arm_q": s.arm_q,
        "arm_dq": s.arm_dq,
        "arm_tau_meas": s.arm_tau_meas,
        "arm_tau_cmd": s.arm_tau_cmd,
        "gripper_q": s.gripper_q,
        "leg_q": s.leg_q,
        "leg_dq": s.leg_dq,
        "leg_tau_meas": s.leg_tau_meas,
        "wheel_dq": s.wheel_dq,
        "imu_quat_wxyz": s.imu_quat_wxyz,
        "imu_gyro": s.imu_gyro,
        "imu_acc": s.imu_acc,
        "base_cmd_nom": d.command.base_cmd_nom,
        "base_cmd_exec": d.base_cmd_exec,
        "phase": phase,
        "stage": d.stage,
        "payload_kg": payload_kg,
        "force_intent": d.command.force_intent_b,
        "steer_q": s.steer_q,
        "arm_q_des": d.jc.arm_q_des,
        "comp_residual": np.zeros(3) if d.comp is None else d.comp.residual,
        "action_source": d.command.action_source,
        "event": d.event,
    }
    nan6 = np.full(6, np.nan)
    if gt is not None:
        row.update(
            gt_tau_ext=gt.tau_ext_nm,
            gt_wrench_ee=gt.wrench_ee,
            gt_wrench_body=gt.wrench_body,
            gt_base_pos=gt.base_pos_m,
            gt_base_quat_wxyz=gt.base_quat_wxyz,
            gt_base_vel=gt.base_vel_lin_w_ang_b,
            gt_contact=gt.contact,
            gt_arm_q=world.data.qpos[world.arm_qadr],
            oracle_tau_free_meas=world.oracle_tau_free_meas(gt.tau_ext_nm),
        )
    else:  # a real robot has no ground truth
        row.update(
            gt_tau_ext=nan6,
            gt_wrench_ee=nan6,
            gt_wrench_body=nan6,
            gt_base_pos=np.full(3, np.nan),
            gt_base_quat_wxyz=np.full(4, np.nan),
            gt_base_vel=nan6,
            gt_contact=False,
            gt_arm_q=nan6,
            oracle_tau_free_meas=nan6,
        )
    if d.estimate is not None:
        e = d.estimate
        row.update(tau_ext_hat=e.tau_ext_nm, est_alpha=e.alpha, est_valid=e.valid, est_age_s=e.age_s)
    if d.comp is not None:
        row.update(comp_proposal=d.comp.proposal, comp_gated=d.comp.shaped is not None and d.comp.shaped.gated)
    return row


class EpisodeLog:
    """Writes `stream_path` (parquet) and `frames_path` (npz) when the episode ends (atomically:
    a crash leaves no partial file). Frames: state, action (what the WBC executed), tick, t_s,
    stage, the ground-truth and (when an estimator runs) estimated histories, the cameras, and —
    for a policy actor — its queries (`chunk_*`: observation time, arrival time, latency, actions)."""

    def __init__(self, stream_path: Path, frames_path: Path | None, episode: int = 0, payload_kg: float = 0.0):
        self.stream_path, self.frames_path = Path(stream_path), frames_path and Path(frames_path)
        self.episode, self.payload_kg = episode, payload_kg

    def on_episode_start(self, loop) -> None:
        self.writer = StreamWriter(self.stream_path)
        self.frames: dict[str, list] = {}
        self.loop = loop

    def on_tick(self, d) -> None:
        loop = self.loop
        self.writer.append(stream_row(d, loop.world, self.episode, d.command.phase, self.payload_kg))
        if d.obs is None or self.frames_path is None:
            return
        o = d.obs
        f = self.frames
        rec = {
            "state": o.state,
            # a frame actor's action as it set it (replayable); else what the WBC executed this tick
            "action": d.command.action
            if d.command.action is not None
            else executed_action(d.jc.arm_q_des, d.command.cmd.gripper_q_target, d.command.base_cmd_nom, loop.wbc),
            "tick": d.k,
            "t_s": o.t_s,
            "stage": d.stage,
        }
        rec.update(o.memory)  # the loop's latch: gripper_held, gripper_held_age (datasets recompute them)
        for tag, h in (("gt", o.interaction_gt), ("est", o.interaction_est)):
            if h is not None:
                rec[f"interaction_{tag}"] = h.values.astype(np.float32)
                rec[f"interaction_{tag}_mask"] = h.mask
        rec.update(o.images)
        for key, v in rec.items():
            f.setdefault(key, []).append(v)

    def on_episode_end(self, loop, result) -> None:
        self.writer.close()
        if self.frames_path is None:
            return
        arrays = {k: np.asarray(v) for k, v in self.frames.items() if len(v)}
        queries = getattr(loop.actor, "queries", None)
        if queries:
            chunks = {c.chunk_id: c for c in loop.actor.exec.history}
            arrays["chunk_t_obs_s"] = np.array([q["t_obs_s"] for q in queries])
            arrays["chunk_t_ready_s"] = np.array([q["t_ready_s"] for q in queries])
            arrays["chunk_latency_s"] = np.array([q["latency_s"] for q in queries])
            arrays["chunk_actions"] = np.stack([chunks[q["chunk_id"]].actions for q in queries]).astype(np.float32)
        self.frames_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_savez(self.frames_path, task_text=np.array(loop.task_text), **arrays)


def chunk_switch_jumps_rad(frames_path: str | os.PathLike) -> np.ndarray:
    """From an episode's frames file: at every chunk switch, the jump of the arm targets (rad, summed
    over the six joints) between what the old chunk and the new one command at the moment the new
    one takes over (both interpolated at 15 Hz, the executor's rule)."""
    with np.load(frames_path) as fr:
        if "chunk_actions" not in fr:
            raise ValueError(f"{frames_path}: no policy chunks in this episode (an operator episode?)")
        a, t_obs, t_ready = fr["chunk_actions"], fr["chunk_t_obs_s"], fr["chunk_t_ready_s"]
    steps = np.arange(a.shape[1])
    out = []
    for i in range(1, len(a)):
        old = [np.interp((t_ready[i] - t_obs[i - 1]) * POLICY_HZ, steps, a[i - 1][:, j]) for j in range(6)]
        new = [np.interp((t_ready[i] - t_obs[i]) * POLICY_HZ, steps, a[i][:, j]) for j in range(6)]
        out.append(np.abs(np.subtract(new, old)).sum())
    return np.array(out)


def executed_frame_steps_rad(frames_path: str | os.PathLike) -> np.ndarray:
    """From an episode's frames file: the executed arm targets' change from one 15 Hz frame to the
    next (rad, summed over the six joints) — what the robot was asked to do, whatever the chunks'
    joining rule (plain switches, RTC, temporal ensembling)."""
    with np.load(frames_path) as fr:
        a = fr["action"][:, :6].astype(np.float64)
    return np.abs(np.diff(a, axis=0)).sum(axis=1)
