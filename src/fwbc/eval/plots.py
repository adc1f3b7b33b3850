"""Plots people would rather look at than read."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fwbc.control.wbc import roll_pitch_from_quat_wxyz  # noqa: E402


def plot_episode(stream: dict[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """Base drift, body pitch and the ground-truth E force over time, contact phases shaded."""
    t = stream["t_s"]
    pos = stream["gt_base_pos"]
    pitch = np.degrees([roll_pitch_from_quat_wxyz(q)[1] for q in stream["gt_base_quat_wxyz"]])
    f_ee = stream["gt_wrench_ee"][:, :3]
    contact = np.asarray(stream["gt_contact"], bool)
    # drift: displacement of the base since the last tick it was commanded to move
    moving = np.any(np.abs(stream["base_cmd_nom"]) > 1e-6, axis=1)
    anchor = np.zeros(len(t), dtype=int)
    last = 0
    for i, mv in enumerate(moving):
        if mv:
            last = i
        anchor[i] = last
    drift_cm = 100 * np.where(moving, 0.0, np.linalg.norm(pos[:, :2] - pos[anchor, :2], axis=1))

    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.fill_between(
            t,
            0,
            1,
            where=contact,
            transform=ax.get_xaxis_transform(),
            color="tab:red",
            alpha=0.12,
            label="arm contact (ground truth)" if i == 0 else None,
        )
        ax.grid(alpha=0.3)
    axes[0].plot(t, drift_cm, color="tab:blue")
    axes[0].set_ylabel("base drift while\ncommanded still [cm]")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].plot(t, pitch, color="tab:green")
    axes[1].set_ylabel("body pitch [deg]")
    for j, c in enumerate("xyz"):
        axes[2].plot(t, f_ee[:, j], label=f"f_{c} (E)")
    axes[2].plot(t, np.linalg.norm(f_ee, axis=1), "k--", lw=1, label="|f|")
    axes[2].set_ylabel("external force\nat E [N]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper left", fontsize=8, ncol=4)
    fig.suptitle(title or "fwbc episode")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_door_estimate(stream: dict[str, np.ndarray], est: dict[str, np.ndarray], path: str | Path) -> Path:
    """A door episode: HSR-Force's ‖τ̂_ext‖ against the ground truth, with the phase labels and α."""
    t = stream["t_s"]
    phase = np.asarray(stream["phase"])
    colors = {"touch": "tab:orange", "transition": "tab:purple", "contact-hold": "tab:red", "release": "tab:green"}
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for name, c in colors.items():
        for ax in axes:
            ax.fill_between(
                t,
                0,
                1,
                where=phase == name,
                transform=ax.get_xaxis_transform(),
                color=c,
                alpha=0.15,
                label=name if ax is axes[0] else None,
            )
    axes[0].plot(t, np.linalg.norm(stream["gt_tau_ext"], axis=1), "k", lw=1.2, label="ground truth ‖τ_ext‖")
    axes[0].plot(t, np.linalg.norm(est["tau_ext_hat"], axis=1), "tab:blue", lw=1.0, label="HSR-Force ‖τ̂_ext‖")
    axes[0].set_ylabel("N·m")
    axes[0].legend(fontsize=8, ncol=3, loc="upper left")
    axes[1].plot(t, est["alpha"], "tab:gray")
    axes[1].set_ylabel("gate α")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("door opening with a closer: estimate vs ground truth vs phase")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
