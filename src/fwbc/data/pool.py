"""Worker processes for independent episodes (collection, benchmark trials): the one home for how
fwbc spreads episodes over cores."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator


def init_worker() -> None:
    """One thread per worker process: N workers use N cores, not N × torch's default."""
    import torch

    torch.set_num_threads(1)


def map_unordered(fn: Callable, jobs: Iterable, workers: int) -> Iterator:
    """fn(job) for every job, yielded as each finishes: in this process when workers ≤ 1, else in
    `workers` spawned processes (MuJoCo's EGL contexts and torch's thread pools do not survive a
    fork). `fn` must be importable (a module-level function) and its jobs picklable."""
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        yield from map(fn, jobs)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=init_worker) as pool:
        for f in as_completed([pool.submit(fn, job) for job in jobs]):
            yield f.result()
