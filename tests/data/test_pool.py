"""Worker processes and Ray tasks give the same results as one process: one home for spreading
independent episodes (collection) and trials (the benchmark) over cores or a cluster."""

import numpy as np
import pytest

from fwbc.data.pool import map_unordered
from fwbc.eval.success_bench import stain_family


def test_processes_give_what_one_process_gives():
    seeds = list(range(6))
    assert sorted(map_unordered(stain_family, seeds, 2)) == sorted(map(stain_family, seeds))


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_tasks_collect_and_benchmark_as_one_process_does(ray_local, tmp_path):
    """`--ray local`: the same episode function as Ray tasks writes the one-worker folder episode
    for episode, and the same trial function gives the in-process record."""
    from fwbc.data.collect import read_manifest
    from fwbc.data.stream import read_stream
    from fwbc.eval import success_bench as sb
    from fwbc.runtime.collect import collect

    assert sorted(map_unordered(stain_family, range(6), 2, ray_address="local")) == sorted(map(stain_family, range(6)))
    kw = dict(task="touch", episodes=2, seed=4, cameras=False, progress=False, export=False)
    collect(tmp_path / "one", **kw)
    collect(tmp_path / "ray", ray_address="local", **kw)
    rows1, rows2 = read_manifest(tmp_path / "one"), read_manifest(tmp_path / "ray")
    assert rows1 == rows2 and len(rows1) == 2
    for r in rows1:
        a, b = read_stream(tmp_path / "one" / r["stream"]), read_stream(tmp_path / "ray" / r["stream"])
        assert all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)
    rec = sb.run_trial("pi05_hold", "door", 7, max_seconds=1.0)
    (ray_rec,) = sb.run_bench(
        ["pi05_hold"],
        ["door"],
        [7],
        tmp_path / "bench",
        ray_address="local",
        max_seconds=1.0,
        videos=False,
        progress=False,
    )
    assert {k: ray_rec[k] for k in ("stage", "seconds", "stage_times_s")} == {
        k: rec[k] for k in ("stage", "seconds", "stage_times_s")
    }
    assert ray_local.is_initialized()  # a Ray instance the caller started is left running


def _fails_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("job 3 fails")
    return x * x


def test_this_process_works_too_and_every_result_is_reported_once():
    """With workers > 1 the calling process runs jobs as well (it need not wait for the spawned ones
    to import); every result is yielded once and reported once through on_result."""
    reported = []
    got = list(map_unordered(stain_family, list(range(8)), 2, on_result=reported.append))
    assert sorted(got) == sorted(map(stain_family, range(8))) == sorted(reported)


def test_a_failing_job_raises_in_the_caller():
    with pytest.raises(ValueError, match="job 3 fails"):
        list(map_unordered(_fails_on_three, list(range(6)), 2))
