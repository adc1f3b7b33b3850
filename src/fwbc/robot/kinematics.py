"""Closed-form leg kinematics in the sagittal plane (hip pitch + knee, equal or unequal links)."""

from __future__ import annotations

import math


def leg_ik_sagittal(x_m: float, z_m: float, thigh_m: float, shank_m: float) -> tuple[float, float]:
    """Hip-pitch and knee angles (rad) that put the wheel centre at (x, z) relative to the hip.

    Joint axes are +y; at zero both links point straight down (−z). The knee bends backwards
    (knee angle < 0), as on the reference robot. The reach is clamped to the workspace.
    """
    # scalar `math` on purpose: this runs four times per 200 Hz tick (numpy scalars cost ~10×)
    dist = min(max(math.hypot(x_m, z_m), abs(thigh_m - shank_m) + 1e-6), thigh_m + shank_m - 1e-6)
    cos_k = (dist * dist - thigh_m * thigh_m - shank_m * shank_m) / (2 * thigh_m * shank_m)
    knee = -math.acos(min(max(cos_k, -1.0), 1.0))
    # angle of the hip→wheel line from −z, positive when the wheel is behind the hip
    phi = math.atan2(-x_m, -z_m)
    # angle between that line and the thigh (law of sines)
    beta = math.atan2(shank_m * math.sin(-knee), thigh_m + shank_m * math.cos(-knee))
    return phi + beta, knee


def leg_fk_sagittal(hip_rad: float, knee_rad: float, thigh_m: float, shank_m: float) -> tuple[float, float]:
    """Wheel-centre (x, z) relative to the hip for the same convention as `leg_ik_sagittal`."""
    x = -thigh_m * math.sin(hip_rad) - shank_m * math.sin(hip_rad + knee_rad)
    z = -thigh_m * math.cos(hip_rad) - shank_m * math.cos(hip_rad + knee_rad)
    return x, z
