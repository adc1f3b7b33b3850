"""The WL&Arm-Sim dataset on disk: its schema (state and action names), manifest, frame files,
LeRobot export and summary. The episodes themselves are run by `fwbc.runtime.collect` (the one
control loop); this module only reads and writes the files.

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
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fwbc.data.jsonl import append_jsonl, read_jsonl
from fwbc.robot.interface import POLICY_HZ  # noqa: F401  (the dataset's frame rate, re-exported)
from fwbc.robot.kinematics import leg_fk_sagittal

CAMERAS = ("base", "hand", "third")

STATE_NAMES = [
    *(f"arm_q_{i}" for i in range(1, 7)),
    "gripper_q",
    "imu_roll",
    "imu_pitch",
    "imu_gyro_x",
    "imu_gyro_y",
    "imu_gyro_z",
    "base_nom_prev_vx",
    "base_nom_prev_vy",
    "base_nom_prev_wz",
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


class DatasetFileError(ValueError):
    """A dataset file is missing, truncated or corrupt (the message names it)."""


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
    stage_times_s: list = field(default_factory=list)  # when each completed stage was reached (s)
    variant: str = ""  # the task variant it ran with (replay needs it)
    task_values: dict = field(default_factory=dict)  # every task parameter as drawn this episode (Task.PARAMS)
    task_params: list = field(default_factory=list)  # the --task-param overrides it ran with (replay needs them)
    dagger: str = ""  # the policy that drove while the operator labelled (DAgger), if any


# memory features (`--memory`): name → batch key; each (1,) per frame, in [0, 1]
MEMORY_KEYS = {
    n: f"observation.{n}"
    for n in ("gripper_held", "gripper_held_age", "gripper_held_age60", "held_base_dx", "held_base_dy")
}
MEMORY_KEY = MEMORY_KEYS["gripper_held"]
# fingers stopped by something between the pads: open is 0.04 m, an empty close ≈ 0; the eraser
# holds them at 0.023 m, the door handle at 0.010 m (the demonstrations' frames)
GRIPPER_HELD_Q_M = (0.005, 0.035)
GRIPPER_HELD_FRAMES = 8  # ≈ 0.5 s at 15 Hz; a close or an opening crosses the band within a frame
# `gripper_held_age` reaches 1 this long after the latch: the 54 wiping demonstrations lift the eraser
# (stage Pick, 2 cm) 0.6–0.7 s after it and open the gripper to put it back 20–49 s after it, so 10 s
# tells the two apart with room on both sides
GRIPPER_HELD_AGE_FULL_S = 10.0
# the same age full only at 60 s, past the demonstrations' 20–49 s to Place: with the 10 s age a policy
# that has not wiped by then reads as much "placing" as "wiping" and goes back (docs/policy.md, session 31)
GRIPPER_HELD_AGE60_FULL_S = 60.0
AGE_FULL_S = {"gripper_held_age": GRIPPER_HELD_AGE_FULL_S, "gripper_held_age60": GRIPPER_HELD_AGE60_FULL_S}
# `held_base_d{x,y}` map a displacement d in [−1, 1] m to (d + 1)/2: wiping's carry from the eraser to the
# board stop is ≈ +0.5 m ahead and −0.7 m aside (eraser at y 0.72 ± 0.03 m, board centred on y 0)
HELD_BASE_SPAN_M = 1.0


class GripperHeldLatch:
    """The episode memory from the gripper encoder alone (a real robot has it too), one value per
    15 Hz frame:
    - `gripper_held`: 1.0 from the frame on which the gripper has held something for
      `GRIPPER_HELD_FRAMES` frames in a row, until the episode ends; 0.0 before. Why: one frame
      cannot tell wiping's pre-grasp (robot at the eraser, gripper open, hand going down) from the
      moment after Place, and the policies drove away from the eraser before picking it.
    - `gripper_held_age`: time since that latch / `GRIPPER_HELD_AGE_FULL_S`, clipped to 1 (0 before).
      Why: with the bit alone, the moment just after the grasp (bit 1, hand at the eraser on the
      table) is the demonstrations' Place, and the policies let go again (docs/policy.md).
    - `gripper_held_age60`: the same over `GRIPPER_HELD_AGE60_FULL_S` (never full within a wiping
      demonstration, so it also tells wiping from placing).
    - `held_base_dx`, `held_base_dy`: how far the base has moved since the latch, ahead and aside in
      its heading at the latch, dead-reckoned from the nominal base commands (the state's
      `base_nom_prev_*`, each held over one frame) — a command odometry, not a position sensor —
      as (d + 1 m)/2 m clipped to [0, 1] (0.5 before the latch). Why: the state has no base motion
      once `base_nom_prev_*` are dropped, and the wiping policies drove past the board's stop
      sideways (docs/policy.md, session 41; not in the wiping recipe: mixed over two runs).
    The same class serves the dataset (`memory_sequences`) and the loop (fwbc.runtime.loop)."""

    def __init__(self):
        self.run, self.held, self.frames_since = 0, False, 0
        self.d_m, self.yaw_rad = np.zeros(2), 0.0  # displacement and heading since the latch

    def update(self, gripper_q_m: float, base_nom_prev=(0.0, 0.0, 0.0)) -> dict[str, float]:
        """Advance one frame (gripper encoder, previous nominal base command vx, vy m/s, wz rad/s);
        the memory features now (name → value in [0, 1])."""
        lo, hi = GRIPPER_HELD_Q_M
        q = float(gripper_q_m)
        self.run = self.run + 1 if lo < q < hi else 0  # NaN is outside the band
        if self.held:
            self.frames_since += 1
            vx, vy, wz = (float(v) if np.isfinite(v) else 0.0 for v in np.asarray(base_nom_prev, float).reshape(3))
            c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
            self.d_m += np.array([c * vx - s * vy, s * vx + c * vy]) / POLICY_HZ
            self.yaw_rad += wz / POLICY_HZ
        self.held = self.held or self.run >= GRIPPER_HELD_FRAMES
        age_s = self.frames_since / POLICY_HZ
        d = np.clip((self.d_m + HELD_BASE_SPAN_M) / (2 * HELD_BASE_SPAN_M), 0.0, 1.0)
        return (
            {"gripper_held": float(self.held)}
            | {n: min(age_s / full, 1.0) for n, full in AGE_FULL_S.items()}
            | {"held_base_dx": float(d[0]), "held_base_dy": float(d[1])}
        )


def memory_sequences(gripper_q_m: np.ndarray, base_nom_prev: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The latch over one episode's frames (gripper_q of each 15 Hz frame, in order, and the frames'
    previous nominal base commands (n, 3); none: standing still): name → (n,)."""
    q = np.asarray(gripper_q_m, float).reshape(-1)
    nom = np.zeros((len(q), 3)) if base_nom_prev is None else np.asarray(base_nom_prev, float).reshape(len(q), 3)
    latch = GripperHeldLatch()
    rows = [latch.update(qi, v) for qi, v in zip(q, nom, strict=True)]
    return {n: np.array([r[n] for r in rows], np.float32) for n in MEMORY_KEYS}


def body_height_m(leg_q: np.ndarray, fig) -> float:
    lg = fig.legs
    ext = [-leg_fk_sagittal(leg_q[3 * i + 1], leg_q[3 * i + 2], lg.thigh_m, lg.shank_m)[1] for i in range(4)]
    return float(np.mean(ext) + lg.wheel_radius_m)


# ---- plans, manifest, resume --------------------------------------------------------------------
def read_manifest(out_dir: Path) -> list[dict]:
    return read_jsonl(Path(out_dir) / "manifest.jsonl", error=DatasetFileError)


def list_episodes(folder: str | os.PathLike, subfolders: bool = False) -> list[tuple[Path, dict]]:
    """(stream path, manifest row) of every finished episode in a dataset folder — and, with
    `subfolders`, in each of its immediate subfolders (a folder of `fwbc collect` outputs), in order.
    The one episode listing (estimator, compensation and policy data all read through it)."""
    root = Path(folder)
    dirs = [root] + (sorted(p for p in root.iterdir() if p.is_dir()) if subfolders and root.exists() else [])
    return [(d / row["stream"], row) for d in dirs for row in read_manifest(d)]


def append_manifest(out_dir: Path, summary: EpisodeSummary) -> None:
    append_jsonl(out_dir / "manifest.jsonl", asdict(summary))


def write_manifest(out_dir: Path, rows: list[dict]) -> None:
    """Replace the manifest by `rows` atomically (written beside it, then renamed)."""
    path = out_dir / "manifest.jsonl"
    tmp = out_dir / "manifest.jsonl.tmp"
    with open(tmp, "w") as f:
        f.write("".join(json.dumps(r) + "\n" for r in rows))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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


REPO_ID = "fwbc/wlarm_sim"


def export_lerobot(out_dir: Path, rows: list[dict], image_px: int | None, workers: int = 1) -> Path:
    """OUT/lerobot: the episodes (in episode order) as one LeRobotDataset v3. With workers > 1,
    contiguous episode ranges are written as shards in parallel and merged by LeRobot's own
    `aggregate_datasets`; the result reads the same, frame for frame (tests/runtime/test_collect.py)."""
    rows = sorted(rows, key=lambda r: r["episode"])
    final, tmp = out_dir / "lerobot", out_dir / "lerobot.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    # shards only with images (the slow part): without them LeRobot's aggregate writes the data through
    # pa.Table.from_pandas, which cannot convert our (13, 2) force-history columns, and the export is cheap
    n = min(workers, len(rows)) if image_px else 1
    if n <= 1:
        _export_shard((out_dir, rows, image_px, tmp))
    else:
        from lerobot.datasets.aggregate import aggregate_datasets

        from fwbc.data.pool import map_unordered

        shards_dir = out_dir / "lerobot_shards.tmp"
        if shards_dir.exists():
            shutil.rmtree(shards_dir)
        bounds = np.linspace(0, len(rows), n + 1).round().astype(int)
        shards = [shards_dir / f"{k:03d}" for k in range(n)]
        jobs = [(out_dir, rows[a:b], image_px, d) for a, b, d in zip(bounds[:-1], bounds[1:], shards, strict=True)]
        list(map_unordered(_export_shard, jobs, n))
        # concatenate_data=False: one parquet file per shard (pandas cannot concatenate the
        # Array2D columns of the force histories: PandasArrayExtensionDtype has no `v`)
        aggregate_datasets([REPO_ID] * n, REPO_ID, roots=shards, aggr_root=tmp, concatenate_data=False)
        shutil.rmtree(shards_dir)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    return final


def _export_shard(job) -> Path:
    out_dir, rows, image_px, root = job
    writer = LeRobotWriter(out_dir, image_px, root)
    for row in sorted(rows, key=lambda r: r["episode"]):
        writer.add(row)
    return writer.finish()


class LeRobotWriter:
    """One LeRobotDataset v3 at `root`, episodes appended one at a time (the caller keeps episode
    order); `finish()` writes the footer. `OrderedExport` feeds it while a collection runs."""

    def __init__(self, out_dir: Path, image_px: int | None, root: Path):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self.out_dir, self.image_px, self.root = Path(out_dir), image_px, Path(root)
        self.ds = LeRobotDataset.create(
            REPO_ID,
            fps=POLICY_HZ,
            features=lerobot_features(image_px),
            root=root,
            robot_type="fwbc_m20_arm_sim",
            use_videos=False,
        )

    def add(self, row: dict) -> None:
        fr = load_frames(self.out_dir / row["frames"])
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
            if self.image_px:
                for c in CAMERAS:
                    frame[f"observation.images.{c}"] = fr[c][j]
            self.ds.add_frame(frame)
        self.ds.save_episode()

    def finish(self) -> Path:
        self.ds.finalize()
        return self.root


class OrderedExport:
    """The LeRobot export written *during* a collection: each finished episode is offered as it
    comes (in any order) and written as soon as every episode before it in `episodes` is, so the
    export overlaps the episodes still running in other processes instead of following them
    (what limits the speed-up of camera-less collection, docs/dataset.md). Written into
    OUT/lerobot.tmp and renamed by `finish`, like `export_lerobot`, with the same result."""

    def __init__(self, out_dir: Path, image_px: int | None, episodes: list[int]):
        self.out_dir = Path(out_dir)
        self.tmp = self.out_dir / "lerobot.tmp"
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.order, self.next, self.pending = sorted(episodes), 0, {}
        self.writer = LeRobotWriter(self.out_dir, image_px, self.tmp)

    def offer(self, row: dict) -> None:
        self.pending[row["episode"]] = row
        while self.next < len(self.order) and self.order[self.next] in self.pending:
            self.writer.add(self.pending.pop(self.order[self.next]))
            self.next += 1

    def finish(self) -> Path:
        """Close the dataset and move it into OUT/lerobot (every planned episode must be written)."""
        if self.next != len(self.order):
            raise RuntimeError(f"{self.out_dir}: the export has {self.next} of {len(self.order)} planned episodes")
        self.writer.finish()
        final = self.out_dir / "lerobot"
        if final.exists():
            shutil.rmtree(final)
        os.replace(self.tmp, final)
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
