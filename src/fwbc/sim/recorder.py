"""`fwbc sim record`: run a scenario in the 200 Hz loop (sim → WBC → sim) and write the stream."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fwbc.control.wbc import WBC
from fwbc.data.stream import StreamWriter
from fwbc.sim.config import SimConfig
from fwbc.sim.robot_sim import SimRobot
from fwbc.sim.scenarios import ScenarioParams, make_scenario

CAMERAS = ("base", "hand", "third")
POLICY_HZ = 15
COS_45 = float(np.cos(np.radians(45)))


@dataclass
class RecordResult:
    stream_path: Path
    n_ticks: int
    fell: bool
    frames_path: Path | None = None


def stream_row(
    s,
    sim: SimRobot,
    wbc: WBC,
    jc,
    gt,
    base_cmd_nom,
    phase: str,
    stage: int,
    payload_kg: float,
    force_intent,
    episode: int,
    comp_residual=None,
) -> dict:
    """One row of the 200 Hz stream (DESIGN.md §3 columns + our extensions) for the current tick."""
    return {
        "t_s": s.t_s,
        "episode": episode,
        "arm_q": s.arm_q,
        "arm_dq": s.arm_dq,
        "arm_tau_meas": s.arm_tau_meas,
        "arm_tau_cmd": sim._tau_cmd[:6],
        "gripper_q": s.gripper_q,
        "leg_q": s.leg_q,
        "leg_dq": s.leg_dq,
        "leg_tau_meas": s.leg_tau_meas,
        "wheel_dq": s.wheel_dq,
        "imu_quat_wxyz": s.imu_quat_wxyz,
        "imu_gyro": s.imu_gyro,
        "imu_acc": s.imu_acc,
        "base_cmd_nom": base_cmd_nom,
        "base_cmd_exec": wbc.last_exec,
        "gt_tau_ext": gt.tau_ext_nm,
        "gt_wrench_ee": gt.wrench_ee,
        "gt_wrench_body": gt.wrench_body,
        "gt_base_pos": gt.base_pos_m,
        "gt_base_quat_wxyz": gt.base_quat_wxyz,
        "gt_base_vel": gt.base_vel,
        "gt_contact": gt.contact,
        "phase": phase,
        "stage": stage,
        "payload_kg": payload_kg,
        "force_intent": force_intent,
        "steer_q": s.steer_q,
        "arm_q_des": jc.arm_q_des,
        "gt_arm_q": sim.data.qpos[sim.arm_qadr],
        "oracle_tau_free_meas": sim.oracle_tau_free_meas(gt.tau_ext_nm),
        "comp_residual": np.zeros(3) if comp_residual is None else comp_residual,
    }


def fell_over(gt_quat_wxyz: np.ndarray, base_z_m: float) -> bool:
    """Tilt beyond 45° or the body down near the floor."""
    _, x, y, _ = gt_quat_wxyz.tolist()
    up_z = 1 - 2 * (x * x + y * y)  # z component of the body's z axis
    return up_z < COS_45 or base_z_m < 0.2


def record(
    scenario: str,
    seconds: float,
    seed: int,
    out_dir: str | os.PathLike,
    *,
    push_n: float = 50.0,
    payload_kg: float = 0.72,
    cameras: bool = False,
    image_px: int = 96,
    config: SimConfig | None = None,
    episode: int = 0,
    progress: bool = True,
    compensation: str = "off",
    chain=None,
) -> RecordResult:
    """Record a scenario. `compensation`: off; on (HSR-Force → projection → generator → shaper, the
    shipped checkpoints unless `chain` is given); gt (the same chain fed the ground-truth load)."""
    if compensation not in ("off", "on", "gt"):
        raise ValueError(f"--compensation must be off, on or gt, got {compensation!r}")
    if compensation != "off" and chain is None:
        from fwbc.compensation.chain import CompensationChain

        chain = CompensationChain.shipped()
    if chain is not None:
        chain.reset()
    params = ScenarioParams(seconds=seconds, push_n=push_n, payload_kg=payload_kg)
    scen = make_scenario(scenario, params)
    cfg = config or SimConfig()
    sim = SimRobot(cfg, world_xml=scen.world_xml())
    wbc = WBC(figures=cfg.figures)
    s = sim.reset(seed=seed)
    scen.setup(sim, wbc, np.random.default_rng(seed + 7919))
    s = sim._observe()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"{scenario}_seed{seed}"
    writer = StreamWriter(out_dir / f"{stem}.parquet")
    renderer = None
    frames: dict[str, list] = {c: [] for c in CAMERAS}
    frame_ticks: list[int] = []
    if cameras:
        import mujoco

        renderer = mujoco.Renderer(sim.model, image_px, image_px)
    n_ticks = int(round(seconds * cfg.control_hz))
    ticks_per_frame = cfg.control_hz / POLICY_HZ
    fell = False
    for k in tqdm(range(n_ticks), desc=f"record {scenario}", unit="tick", disable=not progress, mininterval=1.0):
        cmd, phase, force_intent = scen.command(s.t_s, s, sim, wbc)
        u_nom = np.asarray(cmd.base_vel_cmd, dtype=np.float64).copy()
        residual = None
        if compensation != "off":
            override = sim.ground_truth().tau_ext_nm if compensation == "gt" else None
            co = chain.step(s, u_nom, tau_ext_override=override)
            cmd.base_vel_cmd, residual = co.u_exec, co.residual
        jc = wbc.step(s, cmd)
        sim.write(jc)
        gt = sim.ground_truth()
        writer.append(
            stream_row(s, sim, wbc, jc, gt, u_nom, phase, 0, scen.payload_kg, force_intent, episode, residual)
        )
        if renderer is not None and k >= len(frame_ticks) * ticks_per_frame:
            frame_ticks.append(k)
            for c in CAMERAS:
                renderer.update_scene(sim.data, camera=c)
                frames[c].append(renderer.render())
        s = sim.step()
        if fell_over(gt.base_quat_wxyz, gt.base_pos_m[2]):
            fell = True
            break
    path = writer.close()
    frames_path = None
    if renderer is not None:
        frames_path = out_dir / f"{stem}_frames.npz"
        np.savez_compressed(frames_path, tick=np.array(frame_ticks), **{c: np.array(v) for c, v in frames.items()})
        renderer.close()
    meta = {
        "scenario": scenario,
        "seconds": seconds,
        "seed": seed,
        "push_n": push_n,
        "payload_kg": payload_kg,
        "ticks": writer.n_rows,
        "fell": fell,
        "control_hz": cfg.control_hz,
    }
    (out_dir / f"{stem}.json").write_text(json.dumps(meta, indent=2))
    (out_dir / "sim_config.json").write_text(cfg.to_json())
    return RecordResult(path, writer.n_rows, fell, frames_path)
