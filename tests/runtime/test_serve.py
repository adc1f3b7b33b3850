"""The policy server speaks openpi's protocol to openpi's own client: a remote closed-loop episode
equals the local one; bad requests get an error frame and a closed connection while the server and
a well-behaved client beside it go on; API keys, health check, idle clients, a 100 MB frame."""

import gc
import threading
import urllib.request

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from openpi_client import msgpack_numpy
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from fwbc.runtime.actors import LocalPolicy
from fwbc.runtime.episode import rollout
from fwbc.runtime.observation import PolicyObservation
from fwbc.runtime.serve import PolicyServer, RemotePolicy, ServeConfig, request_from_observation


@pytest.fixture(scope="module")
def server():
    srv = PolicyServer(LocalPolicy("tiny_estimated"), ServeConfig(port=0, idle_timeout_s=2.0)).start()
    yield srv
    srv.stop()


def good_request(spec, seed=1):
    rng = np.random.default_rng(seed)
    px = spec.image_px
    hist = type("H", (), {})()
    hist.values, hist.mask = rng.normal(0, 1, (13, 2)), np.ones(13, bool)
    o = PolicyObservation(
        0.5,
        0,
        rng.normal(0, 0.1, 16).astype(np.float32),
        "open the door and drive through it",
        {c: rng.integers(0, 255, (px, px, 3), dtype=np.uint8) for c in spec.cameras},
        interaction_est=hist,
    )
    return request_from_observation(o, spec, noise_seed=7)


def test_remote_episode_equals_local_and_health(server, tmp_path):
    url = f"ws://127.0.0.1:{server.port}"
    kw = dict(compensation="on", latency_ms=50, max_seconds=1.5)
    local = rollout("tiny_estimated", "door", 3, tmp_path / "local", **kw)
    remote = rollout(url, "door", 3, tmp_path / "remote", **kw)
    a, b = (np.load(r["frames"])["chunk_actions"] for r in (local, remote))
    assert a.shape == b.shape and len(a) >= 3
    np.testing.assert_array_equal(a, b)  # same seeds, same chunks, bit for bit
    assert urllib.request.urlopen(f"http://127.0.0.1:{server.port}/healthz").status == 200
    meta = RemotePolicy(url).client.get_server_metadata()
    assert meta["action_horizon"] == 15 and meta["force"]["k"] == 13 and meta["cameras"] == ["base", "hand", "third"]


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def send(port, payload):
    """Send one frame; return what came back: ("actions", arr) | ("error", text) | ("closed", None)."""
    with connect(f"ws://127.0.0.1:{port}", max_size=None) as ws:
        ws.recv()  # metadata
        try:
            ws.send(payload)
            reply = ws.recv(timeout=30)
        except ConnectionClosed:
            return "closed", None
    if isinstance(reply, str):
        return "error", reply
    return "actions", msgpack_numpy.unpackb(reply)["actions"]


def mutate(req: dict, kind: str, key: str, data) -> bytes | str:
    r = dict(req)
    if kind == "drop":
        r.pop(key)
    elif kind == "nan":
        v = np.array(r[key], dtype=np.float32) if key != "prompt" else None
        if v is None:
            r[key] = float("nan")
        else:
            v.reshape(-1)[0] = np.nan
            r[key] = v
    elif kind == "shape":
        r[key] = np.zeros((3, 5), np.float32)
    elif kind == "type":
        r[key] = data
    elif kind == "extra":
        r["observation/joystick"] = np.zeros(2)
    packed = msgpack_numpy.packb(r)
    if kind == "truncate":
        return packed[: max(1, len(packed) // 3)]
    if kind == "text":
        return "hello"
    if kind == "garbage":
        return bytes([0xC1]) * 64  # 0xC1 is never valid msgpack
    return packed


KEYS = ["observation/state", "observation/images/hand", "observation/force_history", "observation/force_mask", "prompt"]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(["drop", "nan", "shape", "type", "extra", "truncate", "text", "garbage"]),
    key=st.sampled_from(KEYS),
    data=st.one_of(st.integers(-5, 5), st.text(max_size=5), st.lists(st.floats(), max_size=3), st.none()),
)
def test_malformed_requests_are_refused_and_the_server_goes_on(server, kind, key, data):
    # another non-empty string is a valid prompt, not a malformed request
    assume(not (kind == "type" and key == "prompt" and isinstance(data, str) and data))
    req = good_request(server.spec)
    if kind == "nan" and key == "observation/force_mask":
        kind = "drop"  # a bool mask has no NaN
    what, body = send(server.port, mutate(req, kind, key, data))
    assert what in ("error", "closed"), f"{kind} {key} was served"
    if what == "error":
        assert body.startswith("bad request")
    what, body = send(server.port, msgpack_numpy.packb(req))  # the server still serves
    assert what == "actions" and body.shape == (15, 16)


def test_big_frame_idle_client_and_api_key(server):
    gc.collect()
    rss0 = rss_mib()
    idle = connect(f"ws://127.0.0.1:{server.port}")  # connects and never sends
    idle.recv()
    big = msgpack.packb({"observation/state": b"\0" * (100 * 2**20)})
    what, _ = send(server.port, big)  # over the 8 MB bound: the connection is closed
    assert what == "closed"
    del big
    results = []
    t = threading.Thread(
        target=lambda: results.append(send(server.port, msgpack_numpy.packb(good_request(server.spec))))
    )
    t.start()
    t.join(30)
    assert results and results[0][0] == "actions"  # the idle client holds nobody up
    with pytest.raises(ConnectionClosed):
        idle.recv(timeout=10)  # … and is closed after the idle timeout
    gc.collect()
    assert rss_mib() - rss0 < 50  # nothing of the 100 MB frame is kept (client and server share this process)
    keyed = PolicyServer(server.policy, ServeConfig(port=0, api_key="s3cret")).start()
    try:
        with pytest.raises(InvalidStatus):
            RemotePolicy(f"ws://127.0.0.1:{keyed.port}")
        with pytest.raises(InvalidStatus):
            RemotePolicy(f"ws://127.0.0.1:{keyed.port}", api_key="wrong")
        assert RemotePolicy(f"ws://127.0.0.1:{keyed.port}", api_key="s3cret").spec.chunk_size == 15
    finally:
        keyed.stop()


def test_a_memory_policy_asks_for_gripper_held_and_refuses_it_out_of_range(server):
    from dataclasses import replace

    from fwbc.runtime.serve import BadRequest, observation_keys, parse_observation, request_from_observation

    spec = replace(server.spec, memory=("gripper_held", "gripper_held_age"))
    assert {"observation/gripper_held", "observation/gripper_held_age"} <= set(observation_keys(spec))
    req = good_request(spec)
    req["observation/gripper_held"] = np.array([1.0], np.float32)
    req["observation/gripper_held_age"] = np.array([0.25], np.float32)
    o, _ = parse_observation(req, spec)
    assert o.memory == {"gripper_held": 1.0, "gripper_held_age": 0.25}
    assert request_from_observation(o, spec)["observation/gripper_held_age"][0] == 0.25  # the client sends it
    with pytest.raises(BadRequest, match="gripper_held_age"):
        parse_observation({**req, "observation/gripper_held_age": np.array([-0.1], np.float32)}, spec)
    for bad in (np.array([1.5], np.float32), np.array([np.nan], np.float32), np.array([1.0, 0.0], np.float32)):
        with pytest.raises(BadRequest, match="gripper_held"):
            parse_observation({**req, "observation/gripper_held": bad}, spec)
    with pytest.raises(BadRequest, match="gripper_held"):
        parse_observation({k: v for k, v in req.items() if k != "observation/gripper_held"}, spec)
    with pytest.raises(BadRequest, match="unknown keys"):  # a policy without memory does not take it
        parse_observation(req, server.spec)
