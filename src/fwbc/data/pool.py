"""Worker processes for independent episodes (collection, benchmark trials): the one home for how
fwbc spreads episodes over cores."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator


def init_worker() -> None:
    """One thread per worker process: N workers use N cores, not N × torch's default."""
    import torch

    torch.set_num_threads(1)


def map_unordered(
    fn: Callable,
    jobs: Iterable,
    workers: int,
    ray_address: str | None = None,
    on_result: Callable | None = None,
) -> Iterator:
    """fn(job) for every job, yielded as each finishes: in this process when workers ≤ 1; else this
    process is one of `workers` (it starts on the first job at once, while `workers - 1` spawned
    processes import: MuJoCo's EGL contexts and torch's thread pools do not survive a fork); with
    `ray_address` as Ray tasks (one CPU each) on that cluster, or on a Ray instance started here for
    `"local"` (`workers` CPUs). `on_result(result)` is called as soon as a result exists — from a
    helper thread for a spawned worker's, one call at a time — so a caller's record of finished
    work (collect's manifest) does not wait until this process is done with its own job. `fn` must
    be importable (a module-level function) and its jobs picklable; anything it writes must go to a
    folder every node sees."""
    jobs = list(jobs)
    report = _serialised(on_result)
    if ray_address:
        for r in _ray_map(fn, jobs, ray_address, workers):
            report(r)
            yield r
        return
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            r = fn(job)
            report(r)
            yield r
        return
    yield from _local_map(fn, jobs, workers, report)


def _serialised(on_result: Callable | None) -> Callable:
    lock = threading.Lock()

    def report(r) -> None:
        if on_result is not None:
            with lock:
                on_result(r)

    return report


def _local_map(fn: Callable, jobs: list, workers: int, report: Callable) -> Iterator:
    import multiprocessing as mp
    import queue
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    import torch

    todo, lock, finished = deque(jobs), threading.Lock(), queue.Queue()

    def take():
        with lock:
            return todo.popleft() if todo else None

    def feed(pool) -> None:  # keeps every spawned worker busy; jobs are taken one at a time, as a worker frees
        running: set = set()
        try:
            while True:
                while len(running) < workers - 1 and (job := take()) is not None:
                    running.add(pool.submit(fn, job))
                if not running:
                    return
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for f in done:
                    if f.exception() is None:
                        report(f.result())
                    finished.put(f)
        except BaseException as e:  # noqa: BLE001 — handed to the caller's thread
            finished.put(e)

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # this process is a one-core worker too
    first = take()
    pool = ProcessPoolExecutor(workers - 1, mp_context=mp.get_context("spawn"), initializer=init_worker)
    feeder = threading.Thread(target=feed, args=(pool,), daemon=True)
    feeder.start()

    def drain(block: bool) -> Iterator:
        while True:
            try:
                item = finished.get(block=block and feeder.is_alive(), timeout=0.2 if block else None)
            except queue.Empty:
                if block and (feeder.is_alive() or not finished.empty()):
                    continue
                return
            if isinstance(item, BaseException):
                raise item
            yield item.result()  # re-raises a worker's exception here

    try:
        job = first
        while job is not None:
            r = fn(job)
            report(r)
            yield r
            yield from drain(block=False)
            job = take()
        yield from drain(block=True)
    finally:
        with lock:
            todo.clear()  # on an error or an abandoned iteration no new job starts
        feeder.join()
        pool.shutdown(wait=True, cancel_futures=True)
        torch.set_num_threads(threads)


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
