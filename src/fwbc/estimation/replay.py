"""Replay a recorded 200 Hz stream: as the live `ProprioSample`s the estimators consume, and through
any estimator to its estimate columns (`estimate_stream`, what `fwbc estimator run` writes)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from fwbc.robot.interface import CONTROL_HZ, ProprioSample

SAMPLE_FIELDS = (
    "arm_q",
    "arm_dq",
    "arm_tau_meas",
    "arm_tau_cmd",
    "leg_q",
    "leg_dq",
    "leg_tau_meas",
    "steer_q",
    "wheel_dq",
    "imu_quat_wxyz",
    "imu_gyro",
    "imu_acc",
)


ESTIMATORS = ("hsr_force", "gmo_si", "next", "gt_sensor")
GT_SENSOR_LABEL = "GT through sensor (sim)"


def gt_sensor_run(st: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Ground truth passed through the sensor model (sim only): the motor torque plus the true
    external joint torque as the current sensor would read it without its random noise (gain error,
    offset and its drift included), minus the reading. It knows τ_ext, the gain and the offset, so it
    is a reference, not an estimator and not a bound any estimator could reach. (The stream column
    keeps its first name, `oracle_tau_free_meas`, so older recordings still read.)"""
    if "oracle_tau_free_meas" not in st:
        raise ValueError("no oracle_tau_free_meas column: not a sim recording")
    # row k is logged at loop tick k and holds the sample measured at t_s (earlier with sensing
    # latency); the reference of that reading is the row logged at its measurement instant
    k = np.arange(len(st["t_s"]))
    at = np.clip(np.round(np.asarray(st["t_s"], float) * CONTROL_HZ).astype(int), 0, k)
    tau = st["oracle_tau_free_meas"][at] - st["arm_tau_meas"]
    return {"tau_ext_hat": tau, "alpha": np.zeros(len(tau)), "valid": np.all(np.isfinite(tau), axis=1)}


def estimate_stream(st: dict[str, np.ndarray], estimator: str = "hsr_force", checkpoint=None) -> dict[str, np.ndarray]:
    """Run one estimator over a recording and derive what the rest of fwbc reads from it: τ̂_ext,
    the contact descriptor [s, Δs], the DLS wrench at E and about B, ‖f̂‖ and validity."""
    from fwbc.data.checkpoint import shipped
    from fwbc.interaction import WrenchProjector, contact_descriptor_batch

    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose from {', '.join(ESTIMATORS)}")
    if estimator == "gt_sensor":
        out = gt_sensor_run(st)
    else:
        from fwbc.estimation.gmo_si import GMOSI
        from fwbc.estimation.hsr_force import HSRForce
        from fwbc.estimation.learned_baselines import Next

        cls = {"hsr_force": HSRForce, "gmo_si": GMOSI, "next": Next}[estimator]
        if checkpoint is None and estimator not in ("hsr_force", "gmo_si"):
            raise ValueError(f"--estimator {estimator} needs a checkpoint (none is shipped)")
        out = cls.load(checkpoint or shipped(estimator)).run(st)
    tau = out["tau_ext_hat"]
    d, ok = contact_descriptor_batch(tau, st["episode"])
    w_ee, w_b = WrenchProjector().batch(st["arm_q"], tau)
    return {
        "t_s": st["t_s"],
        "alpha": out["alpha"],
        "s": d[:, 0],
        "ds": d[:, 1],
        "force_hat_n": np.linalg.norm(w_ee[:, :3], axis=1),
        "valid": np.asarray(out["valid"], bool) & ok,
        "tau_ext_hat": tau,
        "wrench_ee_hat": w_ee,
        "wrench_body_hat": w_b,
    }


def samples_from_stream(st: dict[str, np.ndarray]) -> Iterator[ProprioSample]:
    for i in range(len(st["t_s"])):
        yield ProprioSample(
            t_s=float(st["t_s"][i]), gripper_q=float(st["gripper_q"][i]), **{f: st[f][i] for f in SAMPLE_FIELDS}
        )
