"""`fwbc collect`: scripted-teleoperation episodes → the WL&Arm-Sim dataset.

Layout of a dataset folder (docs/dataset.md):
  stream/ep_NNNNNN.parquet   the 200 Hz stream of each episode (DESIGN.md §3)
  frames/ep_NNNNNN.npz       its 15 Hz frames (cameras, state, action, frame → stream tick)
  manifest.jsonl             one line per finished episode (written last, so a line means complete)
  lerobot/                   the 15 Hz frames as a LeRobotDataset v3, written with LeRobot's API
Crash safety: every file is written to a temporary name and renamed; an episode is done only
when its manifest line exists, so a killed run loses at most the episode in progress, and
`--resume` continues with the next missing episode index. The LeRobot export is rebuilt from the
finished episodes into a temporary folder and renamed.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from tqdm import tqdm

from fwbc.control.wbc import WBC, roll_pitch_from_quat_wxyz
from fwbc.data.stream import StreamWriter
from fwbc.interaction import ContactDescriptor, InteractionBuffer
from fwbc.robot.kinematics import leg_fk_sagittal
from fwbc.sim.config import SimConfig
from fwbc.sim.recorder import CAMERAS, POLICY_HZ, fell_over, stream_row
from fwbc.sim.robot_sim import SimRobot
from fwbc.sim.scenarios import ScenarioParams, make_scenario
from fwbc.sim.tasks.base import StageTracker, Task, TaskParams
from fwbc.sim.tasks.door import Door, DoorNoCloser
from fwbc.sim.tasks.pick_place import PickPlace
from fwbc.sim.tasks.wipe import Wipe
from fwbc.teleop.door import DoorOperator
from fwbc.teleop.operator import Operator, OperatorOutput
from fwbc.teleop.pick_place import PickPlaceOperator
from fwbc.teleop.wipe import WipeOperator

STATE_NAMES = [
    *(f"arm_q_{i}" for i in range(1, 7)),
    "gripper_q",
    "imu_roll",
    "imu_pitch",
    "imu_gyro_x",
    "imu_gyro_y",
    "imu_gyro_z",
    "base_cmd_prev_vx",
    "base_cmd_prev_vy",
    "base_cmd_prev_wz",
    "body_height",
]
ACTION_NAMES = [
    *(f"arm_q_target_{i}" for i in range(1, 7)),
    "gripper_target",
    "base_vx_nom",
    "base_vy_nom",
    "base_wz_nom",
    "ee_x_b",
    "ee_y_b",
    "ee_z_b",
    "ee_rx_b",
    "ee_ry_b",
    "ee_rz_b",
]
# never model inputs (metadata / privileged): a test checks no model-facing feature is built from them
METADATA_ONLY_COLUMNS = ("force_intent", "phase", "stage", "payload_kg")
TASKS = ("door", "door_no_closer", "wipe", "pick_place", "excite", "calib", "touch")
PAPER_MIX = {
    "pick_place": 0.41,
    "wipe": 0.25,
    "door": 0.16,
    "door_no_closer": 0.05,
    "excite": 0.05,
    "calib": 0.05,
    "touch": 0.03,
}


class DatasetFileError(ValueError):
    """A dataset file is missing, truncated or corrupt (the message names it)."""


# ---- recordings for the estimator, as tasks without stages ----------------------------------------
class Recording(Task):
    """A free-motion / calibration / touch recording: a scenario wrapped as a task (stage stays 0)."""

    stage_names = ("-", "-", "-", "-", "-")

    def __init__(self, params: TaskParams, scenario: str, seconds: float, payload_kg: float = 0.0):
        super().__init__(params)
        self.name = {"payload": "calib"}.get(scenario, scenario)
        self.scenario = make_scenario(scenario, ScenarioParams(seconds=seconds, payload_kg=payload_kg))
        self.max_seconds = seconds
        self.text = {
            "excite": "move the arm freely",
            "calib": f"hold the {payload_kg:g} kg payload",
            "touch": "touch the wall briefly",
        }[self.name]

    def world_xml(self) -> str:
        return self.scenario.world_xml()

    def base_start(self):
        return (0.0, 0.0, 0.0)

    def stage_conditions(self, sim) -> np.ndarray:
        return np.zeros(5, dtype=bool)

    @property
    def payload_kg(self) -> float:
        return self.scenario.payload_kg


class ScenarioOperator(Operator):
    def __init__(self, task: Recording, wbc: WBC):
        super().__init__(task, wbc)
        task.scenario.setup(task.sim, wbc, np.random.default_rng(task.p.seed + 7919))

    def command(self, t, s, sim) -> OperatorOutput:
        cmd, phase, force = self.task.scenario.command(t, s, sim, self.wbc)
        if t >= self.task.max_seconds - 1.0 / sim.control_hz:
            self.done = True
        return OperatorOutput(cmd, np.asarray(cmd.base_vel_cmd, float).copy(), phase, force)


def make_task(name: str, seed: int, episode: int, variant: str = "") -> tuple[Task, type[Operator]]:
    p = TaskParams(seed=seed, variant=variant)
    if name == "pick_place":
        return PickPlace(p), PickPlaceOperator
    if name == "wipe":
        return Wipe(TaskParams(seed=seed, variant=variant or "id")), WipeOperator
    if name == "door":
        return Door(p), DoorOperator
    if name == "door_no_closer":
        return DoorNoCloser(p), DoorOperator
    if name == "excite":
        return Recording(p, "excite", 20.0), ScenarioOperator
    if name == "calib":  # the paper's 0.36 / 0.72 kg alternating, or any mass given as the variant
        mass = float(variant) if variant else (0.36, 0.72)[episode % 2]
        return Recording(p, "payload", 12.0, payload_kg=mass), ScenarioOperator
    if name == "touch":
        return Recording(p, "touch", 12.0), ScenarioOperator
    raise ValueError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")


@dataclass
class EpisodeSummary:
    episode: int
    task: str
    seed: int
    success: bool
    stage: int
    seconds: float
    n_ticks: int
    n_frames: int
    fell: bool
    metrics: dict
    stream: str
    frames: str


def _atomic_savez(path: Path, **arrays) -> None:
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def body_height_m(leg_q: np.ndarray, fig) -> float:
    lg = fig.legs
    ext = [-leg_fk_sagittal(leg_q[3 * i + 1], leg_q[3 * i + 2], lg.thigh_m, lg.shank_m)[1] for i in range(4)]
    return float(np.mean(ext) + lg.wheel_radius_m)


def run_episode(
    task_name: str,
    episode: int,
    seed: int,
    out_dir: Path,
    cameras: bool = True,
    image_px: int = 96,
    variant: str = "",
    config: SimConfig | None = None,
) -> EpisodeSummary:
    task, op_cls = make_task(task_name, seed, episode, variant)
    cfg = config or SimConfig()
    sim = SimRobot(cfg, world_xml=task.world_xml(), equality_xml=task.equality_xml())
    wbc = WBC(figures=cfg.figures)
    s = sim.reset(seed=seed, base_xy_yaw=task.base_start())
    task.setup(sim)
    op = op_cls(task, wbc)  # a recording's scenario sets itself up here (e.g. the payload in the gripper)
    tracker = StageTracker()
    stem = f"ep_{episode:06d}"
    (out_dir / "stream").mkdir(parents=True, exist_ok=True)
    (out_dir / "frames").mkdir(parents=True, exist_ok=True)
    writer = StreamWriter(out_dir / "stream" / f"{stem}.parquet")
    renderer = None
    if cameras:
        import mujoco

        renderer = mujoco.Renderer(sim.model, image_px, image_px)
    frames: dict[str, list] = {
        k: [] for k in ("state", "action", "tick", "t_s", "stage", "interaction_gt", "interaction_gt_mask", *CAMERAS)
    }
    descriptor, gt_buffer = ContactDescriptor(), InteractionBuffer()
    prev_exec = np.zeros(3)
    n_max = int(task.max_seconds * cfg.control_hz)
    ticks_per_frame = cfg.control_hz / POLICY_HZ
    fell = False
    for k in range(n_max):
        out = op.command(s.t_s, s, sim)
        jc = wbc.step(s, out.cmd)
        sim.write(jc)
        task.step_physics(sim)
        gt = sim.ground_truth()
        stage = tracker.update(task.stage_conditions(sim))
        writer.append(
            stream_row(
                s,
                sim,
                wbc,
                jc,
                gt,
                out.base_cmd_nom,
                out.phase,
                stage,
                getattr(task, "payload_kg", 0.0),
                out.force_intent_b,
                episode,
            )
        )
        d, _ = descriptor.step(gt.tau_ext_nm)
        gt_buffer.append(s.t_s, d)
        if k >= len(frames["tick"]) * ticks_per_frame:  # latest-before-query: this tick's sample
            hist = gt_buffer.history_at(s.t_s)
            roll, pitch = roll_pitch_from_quat_wxyz(s.imu_quat_wxyz)
            state = [*s.arm_q, s.gripper_q, roll, pitch, *s.imu_gyro, *prev_exec, body_height_m(s.leg_q, cfg.figures)]
            ee = wbc.ee_pose_body(jc.arm_q_des)
            action = [
                *jc.arm_q_des,
                out.cmd.gripper_q_target,
                *out.base_cmd_nom,
                *ee.translation,
                *pin.log3(ee.rotation),
            ]
            frames["state"].append(np.asarray(state, np.float32))
            frames["action"].append(np.asarray(action, np.float32))
            frames["tick"].append(k)
            frames["t_s"].append(s.t_s)
            frames["stage"].append(stage)
            frames["interaction_gt"].append(hist.values.astype(np.float32))
            frames["interaction_gt_mask"].append(hist.mask)
            if renderer is not None:
                if hasattr(task, "update_visuals"):
                    task.update_visuals(sim)
                for c in CAMERAS:
                    renderer.update_scene(sim.data, camera=c)
                    frames[c].append(renderer.render().copy())
        prev_exec = wbc.last_exec.copy()
        s = sim.step()
        if fell_over(gt.base_quat_wxyz, gt.base_pos_m[2]):
            fell = True
            break
        if op.done:
            break
    if renderer is not None:
        renderer.close()
    stream_path = writer.close()
    arrays = {k: np.asarray(v) for k, v in frames.items() if len(v)}
    frames_path = out_dir / "frames" / f"{stem}.npz"
    _atomic_savez(frames_path, task_text=np.array(task.text), **arrays)
    return EpisodeSummary(
        episode=episode,
        task=task_name,
        seed=seed,
        success=bool(tracker.completed == 5),
        stage=tracker.completed,
        seconds=round(writer.n_rows / cfg.control_hz, 3),
        n_ticks=writer.n_rows,
        n_frames=len(frames["tick"]),
        fell=fell,
        metrics={k: (float(v) if isinstance(v, (int, float, np.floating)) else v) for k, v in task.metrics().items()},
        stream=str(stream_path.relative_to(out_dir)),
        frames=str(frames_path.relative_to(out_dir)),
    )


# ---- plans, manifest, resume --------------------------------------------------------------------
def plan_episodes(task: str | None, mix: str | None, n: int, seed: int) -> list[tuple[int, str, int]]:
    """[(episode index, task, seed)] — deterministic, so `--resume` re-derives the same plan."""
    if n <= 0:
        raise ValueError(f"--episodes must be positive, got {n}")
    if mix is not None:
        if mix != "paper":
            raise ValueError(f"unknown mix {mix!r} (only 'paper')")
        names = list(PAPER_MIX)
        quota = np.array([PAPER_MIX[k] for k in names]) * n
        counts = np.floor(quota).astype(int)
        for i in np.argsort(-(quota - counts))[: n - counts.sum()]:  # largest remainders
            counts[i] += 1
        order = [name for name, c in zip(names, counts, strict=True) for _ in range(c)]
        rng = np.random.default_rng(seed)
        rng.shuffle(order)
    else:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        order = [task] * n
    return [(i, name, seed * 100_003 + i) for i, name in enumerate(order)]


def read_manifest(out_dir: Path) -> list[dict]:
    path = out_dir / "manifest.jsonl"
    if not path.exists():
        return []
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as e:
            raise DatasetFileError(f"{path}: line {n} is not valid JSON (truncated?): {e}") from e
    return rows


def _append_manifest(out_dir: Path, summary: EpisodeSummary) -> None:
    with open(out_dir / "manifest.jsonl", "a") as f:
        f.write(json.dumps(asdict(summary)) + "\n")
        f.flush()
        os.fsync(f.fileno())


def collect(
    out_dir: str | os.PathLike,
    *,
    task: str | None = None,
    mix: str | None = None,
    episodes: int = 1,
    seed: int = 0,
    resume: bool = False,
    cameras: bool = True,
    image_px: int = 96,
    variant: str = "",
    export: bool = True,
    progress: bool = True,
) -> list[dict]:
    out = Path(out_dir)
    plan = plan_episodes(task, mix, episodes, seed)
    done = read_manifest(out)
    if done and not resume:
        raise ValueError(f"{out} already holds {len(done)} episodes: pass --resume to continue, or a new --out")
    meta = {
        "task": task,
        "mix": mix,
        "episodes": episodes,
        "seed": seed,
        "cameras": cameras,
        "image_px": image_px,
        "variant": variant,
    }
    meta_path = out / "collect.json"
    if resume and meta_path.exists():
        old = json.loads(meta_path.read_text())
        if {k: old.get(k) for k in meta} != meta:
            raise ValueError(f"{out}: --resume with different settings than the first run: {old} vs {meta}")
    out.mkdir(parents=True, exist_ok=True)
    meta_path.write_text(json.dumps(meta, indent=2))
    for stray in list(out.glob("*/*.tmp*")):  # the episode a crash interrupted
        stray.unlink()
    have = {row["episode"] for row in done}
    todo = [p for p in plan if p[0] not in have]
    for ep, name, ep_seed in tqdm(todo, desc="collect", unit="episode", disable=not progress):
        summary = run_episode(name, ep, ep_seed, out, cameras=cameras, image_px=image_px, variant=variant)
        _append_manifest(out, summary)
    rows = read_manifest(out)
    if export:
        export_lerobot(out, rows, image_px if cameras else None)
    return rows


# ---- LeRobot export -----------------------------------------------------------------------------
def load_frames(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError as e:
        raise DatasetFileError(f"{path}: no such frames file") from e
    except Exception as e:  # zipfile.BadZipFile, ValueError, OSError on truncated files
        raise DatasetFileError(f"{path}: not a readable frames file (truncated or corrupt?): {e}") from e


def lerobot_features(image_px: int | None) -> dict:
    f = {
        "observation.state": {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
        "action": {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": ACTION_NAMES},
        "observation.interaction_gt": {"dtype": "float32", "shape": (13, 2), "names": None},
        "observation.interaction_gt_mask": {"dtype": "bool", "shape": (13,), "names": None},
        "stream_tick": {"dtype": "int64", "shape": (1,), "names": None},
        "stream_t_s": {"dtype": "float32", "shape": (1,), "names": None},
        "fwbc_episode": {"dtype": "int64", "shape": (1,), "names": None},
        "stage": {"dtype": "int64", "shape": (1,), "names": None},
    }
    if image_px:
        for c in CAMERAS:
            f[f"observation.images.{c}"] = {
                "dtype": "image",
                "shape": (image_px, image_px, 3),
                "names": ["height", "width", "channels"],
            }
    return f


def export_lerobot(out_dir: Path, rows: list[dict], image_px: int | None, repo_id: str = "fwbc/wlarm_sim") -> Path:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    final = out_dir / "lerobot"
    tmp = out_dir / "lerobot.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    ds = LeRobotDataset.create(
        repo_id,
        fps=POLICY_HZ,
        features=lerobot_features(image_px),
        root=tmp,
        robot_type="fwbc_m20_arm_sim",
        use_videos=False,
    )
    for row in sorted(rows, key=lambda r: r["episode"]):
        fr = load_frames(out_dir / row["frames"])
        text = str(fr["task_text"])
        for j in range(len(fr["tick"])):
            frame = {
                "observation.state": fr["state"][j],
                "action": fr["action"][j],
                "observation.interaction_gt": fr["interaction_gt"][j],
                "observation.interaction_gt_mask": fr["interaction_gt_mask"][j],
                "stream_tick": np.array([fr["tick"][j]], np.int64),
                "stream_t_s": np.array([fr["t_s"][j]], np.float32),
                "fwbc_episode": np.array([row["episode"]], np.int64),
                "stage": np.array([fr["stage"][j]], np.int64),
                "task": text,
            }
            if image_px:
                for c in CAMERAS:
                    frame[f"observation.images.{c}"] = fr[c][j]
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    return final


def dataset_info(out_dir: str | os.PathLike) -> dict:
    """Summary of a dataset folder: episodes, hours, composition, stage success (reads every file)."""
    from fwbc.data.stream import read_stream

    out = Path(out_dir)
    rows = read_manifest(out)
    if not rows:
        raise DatasetFileError(f"{out}: no manifest.jsonl with finished episodes")
    by_task: dict[str, dict] = {}
    for r in rows:
        st = read_stream(out / r["stream"])  # raises StreamFileError naming a bad file
        if len(st["t_s"]) != r["n_ticks"]:
            raise DatasetFileError(f"{out / r['stream']}: {len(st['t_s'])} rows, manifest says {r['n_ticks']}")
        load_frames(out / r["frames"])
        t = by_task.setdefault(r["task"], {"episodes": 0, "seconds": 0.0, "success": 0, "stage_reached": [0] * 6})
        t["episodes"] += 1
        t["seconds"] += r["seconds"]
        t["success"] += int(r["success"])
        t["stage_reached"][r["stage"]] += 1
    n = len(rows)
    return {
        "episodes": n,
        "hours": round(sum(r["seconds"] for r in rows) / 3600, 4),
        "composition": {k: round(v["episodes"] / n, 3) for k, v in sorted(by_task.items())},
        "tasks": by_task,
        "lerobot": (out / "lerobot" / "meta" / "info.json").exists(),
    }
