"""Worker processes for independent episodes (collection, benchmark trials): the one home for how
fwbc spreads episodes over cores."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator


def init_worker() -> None:
    """One thread per worker process: N workers use N cores, not N × torch's default."""
    import torch

    torch.set_num_threads(1)


def map_unordered(fn: Callable, jobs: Iterable, workers: int, ray_address: str | None = None) -> Iterator:
    """fn(job) for every job, yielded as each finishes: in this process when workers ≤ 1, else in
    `workers` spawned processes (MuJoCo's EGL contexts and torch's thread pools do not survive a
    fork); with `ray_address` as Ray tasks (one CPU each) on that cluster, or on a Ray instance
    started here for `"local"` (`workers` CPUs). `fn` must be importable (a module-level function)
    and its jobs picklable; anything it writes must go to a folder every node sees."""
    jobs = list(jobs)
    if ray_address:
        yield from _ray_map(fn, jobs, ray_address, workers)
        return
    if workers <= 1 or len(jobs) <= 1:
        yield from map(fn, jobs)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=init_worker) as pool:
        for f in as_completed([pool.submit(fn, job) for job in jobs]):
            yield f.result()


def _ray_call(fn: Callable, job):
    init_worker()
    return fn(job)


def _ray_map(fn: Callable, jobs: list, address: str, workers: int) -> Iterator:
    try:
        import ray
    except ImportError as e:
        raise RuntimeError("--ray needs Ray: pip install 'fwbc[ray]'") from e
    started = not ray.is_initialized()
    if started:
        if address == "local":  # a one-machine Ray instance (Ray ≥ 2.44 has no in-process local mode)
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address)
    try:
        remote = ray.remote(num_cpus=1)(_ray_call)
        pending = [remote.remote(fn, job) for job in jobs]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            yield ray.get(ready[0])
    finally:
        if started:
            ray.shutdown()
