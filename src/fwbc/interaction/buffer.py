"""Causal 200 Hz → 15 Hz synchronisation: a ring of timestamped descriptors and `history_at(t)`.

`history_at(t)` returns the K most recent samples with timestamp ≤ t (latest-before-query; never a
later one), oldest first, zero-padded at the front with mask False when fewer exist. Samples whose
values were non-finite are stored but masked (never used). When the newest sample ≤ t is older than
`stale_after_s`, the whole history is masked and `stale` is set. Appending samples after t never
changes the answer for t, as long as t's samples are still in the ring; a query reaching back past
what the ring has dropped raises instead of answering differently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HISTORY_K = 13  # descriptor samples per force history (60 ms at 200 Hz; paper, DESIGN.md §3): defined here only


@dataclass(frozen=True)
class BufferConfig:
    k: int = HISTORY_K
    channels: int = 2  # [s, Δs]
    capacity: int = 400  # 2 s at 200 Hz
    stale_after_s: float = 0.025  # newest sample older than this (5 ticks) → stale


@dataclass
class History:
    values: np.ndarray  # (K, C), zeros where masked
    t_s: np.ndarray  # (K,), nan where padded
    mask: np.ndarray  # (K,) bool: a real, finite, fresh sample
    stale: bool  # newest sample ≤ t is older than the staleness limit (or none exists)

    @property
    def any_valid(self) -> bool:
        return bool(self.mask.any())


class InteractionBuffer:
    def __init__(self, config: BufferConfig | None = None):
        self.cfg = config or BufferConfig()
        if self.cfg.capacity < self.cfg.k:
            raise ValueError("capacity must be at least k")
        c = self.cfg.capacity
        # each sample is written twice (i % c and i % c + c) so any c-long window is contiguous
        self._t = np.full(2 * c, np.nan)
        self._v = np.zeros((2 * c, self.cfg.channels))
        self._ok = np.zeros(2 * c, dtype=bool)
        self.reset()

    def reset(self) -> None:
        self._n = 0  # samples appended since reset
        self._last_t = -math.inf
        self.n_rejected_nonfinite = 0

    def __len__(self) -> int:
        return min(self._n, self.cfg.capacity)

    def append(self, t_s: float, value: np.ndarray) -> bool:
        """Add one sample. Out-of-order, duplicate or non-finite timestamps raise ValueError;
        non-finite values are stored masked and counted. Returns whether the value is usable."""
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"InteractionBuffer.append: timestamp is not finite ({t_s})")
        if t <= self._last_t:
            raise ValueError(f"InteractionBuffer.append: timestamp {t} is not after the previous one ({self._last_t})")
        v = np.asarray(value, dtype=np.float64)
        if v.shape != (self.cfg.channels,):
            raise ValueError(f"InteractionBuffer.append: value shape {v.shape}, expected ({self.cfg.channels},)")
        ok = bool(np.all(np.isfinite(v)))
        if not ok:
            self.n_rejected_nonfinite += 1
            v = np.zeros(self.cfg.channels)
        c = self.cfg.capacity
        for j in (self._n % c, self._n % c + c):
            self._t[j], self._v[j], self._ok[j] = t, v, ok
        self._n += 1
        self._last_t = t
        return ok

    def history_at(self, t_s: float) -> History:
        k, c = self.cfg.k, self.cfg.capacity
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"history_at: query time is not finite ({t_s})")
        n_kept = min(self._n, c)
        first = self._n - n_kept  # logical index of the oldest kept sample
        start = first % c
        window_t = self._t[start : start + n_kept]
        end = int(np.searchsorted(window_t, t, side="right"))  # samples [0, end) have t_i ≤ t
        lo = end - k
        if lo < 0 and first > 0:
            raise ValueError(
                f"history_at({t}): the samples before this time were dropped from the ring "
                f"(capacity {c}); query a more recent time"
            )
        take = slice(start + max(lo, 0), start + end)
        n = end - max(lo, 0)
        values = np.zeros((k, self.cfg.channels))
        ts = np.full(k, np.nan)
        mask = np.zeros(k, dtype=bool)
        values[k - n :] = self._v[take]
        ts[k - n :] = self._t[take]
        mask[k - n :] = self._ok[take]
        stale = n == 0 or (t - ts[-1]) > self.cfg.stale_after_s
        if stale:
            mask[:] = False
        values[~mask] = 0.0
        return History(values, ts, mask, bool(stale))


def histories_at(
    t_s: np.ndarray, values: np.ndarray, queries_s: np.ndarray, config: BufferConfig | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batch twin for datasets: histories for many query times from one episode's arrays.

    `t_s` (T,) strictly increasing, `values` (T, C) (non-finite rows are masked), `queries_s` (Q,).
    Returns (values (Q, K, C), mask (Q, K), stale (Q,)) equal to the streaming buffer's answers
    (with a capacity that holds the whole episode).
    """
    cfg = config or BufferConfig()
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    q = np.asarray(queries_s, dtype=np.float64)
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ValueError("histories_at: timestamps must be finite and strictly increasing")
    if not np.all(np.isfinite(q)):
        raise ValueError("histories_at: query times must be finite")
    ok = np.all(np.isfinite(v), axis=1)
    v = np.where(ok[:, None], v, 0.0)
    k = cfg.k
    end = np.searchsorted(t, q, side="right")  # (Q,)
    idx = end[:, None] - k + np.arange(k)[None, :]  # (Q, K) logical indices, oldest first
    real = idx >= 0
    idx_c = np.clip(idx, 0, max(len(t) - 1, 0))
    out_v = np.where(real[..., None], v[idx_c], 0.0) if len(t) else np.zeros((len(q), k, v.shape[1]))
    mask = real & ok[idx_c] if len(t) else np.zeros((len(q), k), dtype=bool)
    newest_t = np.where(end > 0, t[np.clip(end - 1, 0, None)] if len(t) else np.nan, np.nan)
    stale = (end == 0) | ((q - newest_t) > cfg.stale_after_s)
    mask &= ~stale[:, None]
    out_v = np.where(mask[..., None], out_v, 0.0)
    return out_v, mask, stale
