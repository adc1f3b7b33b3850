"""Round trip of one policy query over loopback (openpi-client → `fwbc serve` → the tiny policy) against
the local call of the same policy on the same request, interleaved in one process.
Target (issue 16): overhead ≤ 5 ms per request at the tiny size. One core: `taskset -c 0 python …`
[--json docs/serving/serve_latency.json]."""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from fwbc.eval.report import add_json_arg, write_figures
from fwbc.runtime.actors import LocalPolicy
from fwbc.runtime.observation import PolicyObservation
from fwbc.runtime.serve import PolicyServer, RemotePolicy, ServeConfig, parse_observation, request_from_observation


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default="tiny_estimated")
    ap.add_argument("--n", type=int, default=100)
    add_json_arg(ap, "docs/serving/serve_latency.json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    local = LocalPolicy(a.policy)
    server = PolicyServer(LocalPolicy(a.policy), ServeConfig(port=0)).start()
    remote = RemotePolicy(f"ws://127.0.0.1:{server.port}")
    spec, rng = local.spec, np.random.default_rng(0)
    hist = type("H", (), {"values": rng.normal(0, 1, (13, 2)), "mask": np.ones(13, bool)})()
    imgs = {c: rng.integers(0, 255, (spec.image_px, spec.image_px, 3), dtype=np.uint8) for c in spec.cameras}
    obs = PolicyObservation(0.0, 0, np.zeros(16, np.float32), "open the door", imgs, hist, hist)
    o, _ = parse_observation(request_from_observation(obs, spec), spec)  # what the server hands the policy
    t_local, t_remote = [], []
    for i in range(a.n + 5):  # interleaved, so both see the same machine load; 5 warm-up rounds
        t0 = time.perf_counter()
        local(o, noise_seed=i)
        t1 = time.perf_counter()
        remote(obs)
        t2 = time.perf_counter()
        if i >= 5:
            t_local.append(t1 - t0)
            t_remote.append(t2 - t1)
    server.stop()
    lo, re = 1e3 * np.median(t_local), 1e3 * np.median(t_remote)
    print(f"{a.policy}: local call {lo:.2f} ms, over loopback {re:.2f} ms (median of {a.n}); overhead {re - lo:.2f} ms")
    print(f"  p95 local {1e3 * np.percentile(t_local, 95):.2f} ms, remote {1e3 * np.percentile(t_remote, 95):.2f} ms")
    figs = {"policy": a.policy, "requests": a.n, "local_median_ms": lo, "remote_median_ms": re, "overhead_ms": re - lo}
    figs |= {"local_p95_ms": 1e3 * np.percentile(t_local, 95), "remote_p95_ms": 1e3 * np.percentile(t_remote, 95)}
    write_figures(a.json, figs)


if __name__ == "__main__":
    main()
