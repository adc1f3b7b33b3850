"""The 200 Hz stream (DESIGN.md §3): schema, crash-safe parquet writer, validating reader.

One row per tick; vectors are fixed-size list columns. Required columns are never renamed;
columns past the required set are extensions (documented in docs/data.md).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

# name -> width (0 = scalar) and arrow type of the elements
REQUIRED_COLUMNS: dict[str, tuple[int, pa.DataType]] = {
    "t_s": (0, pa.float64()),
    "episode": (0, pa.int64()),
    "arm_q": (6, pa.float64()),
    "arm_dq": (6, pa.float64()),
    "arm_tau_meas": (6, pa.float64()),
    "arm_tau_cmd": (6, pa.float64()),
    "gripper_q": (0, pa.float64()),
    "leg_q": (12, pa.float64()),
    "leg_dq": (12, pa.float64()),
    "leg_tau_meas": (12, pa.float64()),
    "wheel_dq": (4, pa.float64()),
    "imu_quat_wxyz": (4, pa.float64()),
    "imu_gyro": (3, pa.float64()),
    "imu_acc": (3, pa.float64()),
    "base_cmd_nom": (3, pa.float64()),
    "base_cmd_exec": (3, pa.float64()),
    "gt_tau_ext": (6, pa.float64()),
    "gt_wrench_ee": (6, pa.float64()),
    "gt_wrench_body": (6, pa.float64()),
    "gt_base_pos": (3, pa.float64()),
    "gt_base_quat_wxyz": (4, pa.float64()),
    "gt_base_vel": (6, pa.float64()),
    "gt_contact": (0, pa.bool_()),
    "phase": (0, pa.string()),
    "stage": (0, pa.int64()),
    "payload_kg": (0, pa.float64()),
    "force_intent": (3, pa.float64()),
}
# our extensions (never inputs that models must rely on unless documented)
EXTENSION_COLUMNS: dict[str, tuple[int, pa.DataType]] = {
    "steer_q": (4, pa.float64()),
    "arm_q_des": (6, pa.float64()),
    "gt_arm_q": (6, pa.float64()),
    "oracle_tau_free_meas": (6, pa.float64()),  # sim-only: noise-free reading of the free dynamics
    "comp_residual": (3, pa.float64()),  # the shaped compensation residual (0 when compensation is off)
    # what the runtime computed live at this tick (docs/runtime.md); NaN / False / "" where not run
    "tau_ext_hat": (6, pa.float64()),  # the live estimator's τ̂_ext (gt convention)
    "est_alpha": (0, pa.float64()),
    "est_valid": (0, pa.bool_()),
    "est_age_s": (0, pa.float64()),  # loop time minus the time of the sample the estimate came from
    "comp_proposal": (3, pa.float64()),  # the generator's proposal before shaping
    "comp_gated": (0, pa.bool_()),  # the shaper forced the residual's target to zero
    "action_source": (0, pa.string()),  # which chunk / index (or hold) the actor executed
    "event": (0, pa.string()),  # a fault or reaction at this tick ("" when none)
}
# columns a writer may leave out (filled with their "not run" value)
OPTIONAL_DEFAULTS: dict[str, object] = {
    "tau_ext_hat": np.full(6, np.nan),
    "est_alpha": float("nan"),
    "est_valid": False,
    "est_age_s": float("nan"),
    "comp_proposal": np.zeros(3),
    "comp_gated": False,
    "action_source": "",
    "event": "",
}
STREAM_COLUMNS = {**REQUIRED_COLUMNS, **EXTENSION_COLUMNS}


def atomic_savez(path: str | os.PathLike, /, *, compressed: bool = True, **arrays) -> None:
    """np.savez(_compressed) to `path` through a temporary file of this writer's own, then a rename: a
    crash leaves no partial file, and two writers of one path (two trainings filling one folder's cache)
    cannot take each other's temporary file away."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp.npz")
    try:
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class StreamFileError(ValueError):
    """A stream file is missing, truncated, corrupt or does not follow the schema."""


class StreamWriter:
    """Collects rows in memory and writes one parquet file atomically (tmp + rename).

    A crash before `close()` leaves no partial file behind; an existing file is never touched
    until the new one is complete.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._cols: dict[str, list] = {k: [] for k in STREAM_COLUMNS}
        self.n_rows = 0

    def append(self, row: dict) -> None:
        missing = self._cols.keys() - row.keys() - OPTIONAL_DEFAULTS.keys()
        if missing:
            raise KeyError(f"stream row lacks columns: {sorted(missing)}")
        for k, lst in self._cols.items():
            lst.append(row[k] if k in row else OPTIONAL_DEFAULTS[k])
        self.n_rows += 1

    def table(self) -> pa.Table:
        arrays, names = [], []
        for name, (width, typ) in STREAM_COLUMNS.items():
            vals = self._cols[name]
            if width:
                flat = np.asarray(vals, dtype=np.float64).reshape(len(vals), width)
                arr = pa.FixedSizeListArray.from_arrays(pa.array(flat.ravel(), type=typ), width)
            else:
                arr = pa.array(vals, type=typ)
            arrays.append(arr)
            names.append(name)
        return pa.Table.from_arrays(arrays, names=names)

    def close(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(self.path.suffix + ".tmp")
        pq.write_table(self.table(), tmp)
        os.replace(tmp, self.path)
        return self.path


def read_stream(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load a stream file as {column: ndarray (T,) or (T, width)}; clear error on bad files."""
    path = Path(path)
    if not path.exists():
        raise StreamFileError(f"{path}: no such stream file")
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise StreamFileError(f"{path}: not a readable parquet stream (truncated or corrupt?): {e}") from e
    missing = [c for c in REQUIRED_COLUMNS if c not in table.column_names]
    if missing:
        raise StreamFileError(f"{path}: missing required columns {missing}")
    out: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        width = STREAM_COLUMNS.get(name, (None,))[0]
        if pa.types.is_fixed_size_list(col.type):
            w = col.type.list_size
            if width is not None and w != width:
                raise StreamFileError(f"{path}: column {name} has width {w}, expected {width}")
            out[name] = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), w)
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
    return out
