"""The one train / held-out split of a dataset's episodes, by name (`SPLITS`).

Every consumer (estimator benchmark, compensation generator, policy) splits with `heldout_split`,
so "held out" means one thing per name and is reproducible from the name alone. Episodes are
indexed in manifest order (their collection order; each episode's scene is drawn from its own seed,
so the last ones are as random a sample as any). A rule holds out either a fraction or a number of
episodes (at most a third), taken from the end or, with a seed, drawn at random.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SplitRule:
    fraction: float | None = None  # held-out share of the episodes (at least one)
    count: int | None = None  # or this many held out (at most a third of them)
    seed: int | None = None  # None: the last episodes are held out; else a seeded draw


SPLITS: dict[str, SplitRule] = {
    "estimator": SplitRule(count=25),  # per recording kind (docs/estimation.md)
    "compensation": SplitRule(fraction=0.25, seed=0),  # docs/compensation.md
    "policy": SplitRule(fraction=0.2),  # docs/policy.md
}


def heldout_split(n_episodes: int, rule: SplitRule | str) -> tuple[list[int], list[int]]:
    """(train, held-out) episode indices, both ascending. One episode is never held out: all train."""
    r = SPLITS[rule] if isinstance(rule, str) else rule
    n = int(n_episodes)
    if n < 0:
        raise ValueError(f"n_episodes must be >= 0, got {n}")
    if (r.fraction is None) == (r.count is None):
        raise ValueError("a split rule holds out either a fraction or a count")
    if n < 2:
        return list(range(n)), []
    n_test = max(1, round(n * r.fraction)) if r.fraction is not None else min(r.count, max(1, n // 3))
    n_test = min(n_test, n - 1)
    if r.seed is None:
        test = list(range(n - n_test, n))
    else:
        test = sorted(int(i) for i in np.random.default_rng(r.seed).permutation(n)[:n_test])
    held = set(test)
    return [i for i in range(n) if i not in held], test
