"""Contact descriptor d_t = [s_t, Δs_t] with s_t = ‖τ̂_ext,t‖₂ (paper Eq. 6–8).

Defined at the edges: the first sample of an episode (or the first after `reset` or after an
invalid sample) has Δs = 0, since there is no previous strength to difference against. A
non-finite τ̂_ext gives d = [nan, nan] with `valid = False`; it is never turned into a number.
"""

from __future__ import annotations

import math

import numpy as np


class ContactDescriptor:
    """Streaming form: `step(tau_ext)` once per 200 Hz tick."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._prev_s: float | None = None

    def step(self, tau_ext_nm: np.ndarray) -> tuple[np.ndarray, bool]:
        tau = np.asarray(tau_ext_nm, dtype=np.float64)
        if tau.shape != (6,):
            raise ValueError(f"tau_ext must have shape (6,), got {tau.shape}")
        s = math.sqrt(float(tau @ tau))
        if not math.isfinite(s):
            self._prev_s = None
            return np.array([math.nan, math.nan]), False
        ds = 0.0 if self._prev_s is None else s - self._prev_s
        self._prev_s = s
        return np.array([s, ds]), True


def contact_descriptor_batch(
    tau_ext_nm: np.ndarray, episode: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Batch twin over a (T, 6) array; `episode` (T,) restarts Δs where it changes.

    Returns (d (T, 2), valid (T,)), equal to running `ContactDescriptor.step` over the rows with a
    `reset()` at each new episode (tests/interaction/test_descriptor.py).
    """
    tau = np.asarray(tau_ext_nm, dtype=np.float64)
    if tau.ndim != 2 or tau.shape[1] != 6:
        raise ValueError(f"tau_ext must have shape (T, 6), got {tau.shape}")
    s = np.sqrt(np.einsum("ij,ij->i", tau, tau))
    valid = np.isfinite(s)
    s = np.where(valid, s, np.nan)
    restart = np.ones(len(s), dtype=bool)
    restart[1:] = ~valid[:-1]  # after an invalid sample Δs restarts at 0
    if episode is not None:
        ep = np.asarray(episode)
        restart[1:] |= ep[1:] != ep[:-1]
    ds = np.zeros(len(s))
    ds[1:] = s[1:] - s[:-1]
    ds[restart] = 0.0
    ds[~valid] = np.nan
    return np.stack([s, ds], axis=1), valid
