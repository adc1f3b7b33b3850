"""`fwbc sim record`: a scripted scenario (stand, drive, push, payload, excite, wall, touch) through
the one loop, written as a stream (+ optional camera frames), with optional compensation."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from fwbc.control.wbc import WBC
from fwbc.runtime.actors import ScenarioActor
from fwbc.runtime.log import EpisodeLog
from fwbc.runtime.loop import ControlLoop
from fwbc.runtime.observation import Cameras
from fwbc.sim.config import SimConfig
from fwbc.sim.robot_sim import SimRobot
from fwbc.sim.tasks.base import TaskParams
from fwbc.sim.tasks.recording import Recording
from fwbc.teleop.scenario import ScenarioOperator


@dataclass
class RecordResult:
    stream_path: Path
    n_ticks: int
    fell: bool
    frames_path: Path | None = None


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
    task = Recording(TaskParams(seed=seed), scenario, seconds, payload_kg=payload_kg, push_n=push_n)
    cfg = config or SimConfig()
    sim = SimRobot(cfg, world_xml=task.world_xml(), equality_xml=task.equality_xml())
    wbc = WBC(figures=cfg.figures)
    s = sim.reset(seed=seed)
    task.setup(sim)
    op = ScenarioOperator(task, wbc)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"{scenario}_seed{seed}"
    frames_path = out_dir / f"{stem}_frames.npz" if cameras else None
    log = EpisodeLog(out_dir / f"{stem}.parquet", frames_path, episode, task.payload_kg)
    cams = Cameras(sim.model, image_px) if cameras else None
    estimator = chain.est if (chain is not None and compensation == "on") else None
    loop = ControlLoop(
        sim,
        wbc,
        ScenarioActor(op, sim),
        world=sim,
        estimator=estimator,
        chain=chain,
        compensation=compensation,
        cameras=cams,
        frames=cameras,
        subscribers=[log],
    )
    loop.reset(s)
    try:
        res = loop.run(int(round(seconds * cfg.control_hz)), progress=progress, desc=f"record {scenario}")
    finally:
        if cams is not None:
            cams.close()
    meta = {
        "scenario": scenario,
        "seconds": seconds,
        "seed": seed,
        "push_n": push_n,
        "payload_kg": payload_kg,
        "ticks": res.n_ticks,
        "fell": res.fell,
        "control_hz": cfg.control_hz,
        "compensation": compensation,
    }
    (out_dir / f"{stem}.json").write_text(json.dumps(meta, indent=2))
    (out_dir / "sim_config.json").write_text(cfg.to_json())
    return RecordResult(log.stream_path, res.n_ticks, res.fell, frames_path)
