"""Serve a policy the way π0.5 users already do: openpi's websocket protocol (`fwbc serve`).

Protocol (openpi's `websocket_policy_server`, checked against openpi-client 0.1.2):
- plain `ws://HOST:PORT`; the first frame after connecting is the policy metadata (msgpack);
- each observation (a msgpack-numpy dict) is answered by a dict with `actions` (H × 16, float32),
  `server_timing` and `policy_timing` (milliseconds);
- a request that cannot be served is answered with a text frame saying why, and that connection is
  closed (as openpi does); every other client is served on;
- `GET /healthz` answers 200.
Beyond openpi: the server binds to loopback unless told otherwise, checks `Authorization: Api-Key …`
when a key is configured (openpi's client sends it; openpi's server never checks), bounds the frame
size (`max_message_bytes`), closes connections idle for `idle_timeout_s`, and validates every key,
dtype, shape and value of an observation before the policy sees it.

Observation keys (docs/serving.md): `observation/state` (16,) float, `observation/images/<camera>`
(N, N, 3) uint8 for every camera the metadata names, `observation/force_history` (K, 2) float and
`observation/force_mask` (K,) bool when the policy uses force, `prompt` (str), `t_s` (float, the
observation's time) and optionally `noise_seed` (int: the flow-matching noise of this query, for
reproducible rollouts).
"""

from __future__ import annotations

import hmac
import http
import logging
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from fwbc.interaction.buffer import BufferConfig, History
from fwbc.runtime.observation import N_STATE, PolicyObservation

log = logging.getLogger("fwbc.serve")
FORCE_K, FORCE_CHANNELS = BufferConfig().k, BufferConfig().channels


class BadRequest(ValueError):
    """An observation the server refuses (the message is sent back as the error text frame)."""


@dataclass(frozen=True)
class ServeConfig:
    host: str = "127.0.0.1"
    port: int = 8000
    api_key: str | None = None
    max_message_bytes: int = 8 * 2**20  # three 224 px images are 0.45 MB; 8 MB is ample
    idle_timeout_s: float = 300.0


def metadata(spec) -> dict:
    """What a client needs to know (openpi sends its policy metadata the same way)."""
    return {
        "policy_type": spec.policy_type,
        "action_horizon": spec.chunk_size,
        "n_action_steps": spec.n_action_steps,
        "action_dim": spec.action_dim,
        "fps": spec.fps,
        "cameras": list(spec.cameras),
        "image_px": spec.image_px,
        "state_dim": spec.state_dim,
        "force": {"source": spec.force_source, "k": FORCE_K, "channels": FORCE_CHANNELS, "rate_hz": 200},
        "memory": list(spec.memory),
        "keys": observation_keys(spec),
    }


def observation_keys(spec) -> list[str]:
    keys = ["observation/state", "prompt", "t_s"] + [f"observation/images/{c}" for c in spec.cameras]
    if spec.force_source != "none":
        keys += ["observation/force_history", "observation/force_mask"]
    keys += [f"observation/{n}" for n in spec.memory]
    return keys


def _array(obs: dict, key: str, shape: tuple, kinds: str) -> np.ndarray:
    if key not in obs:
        raise BadRequest(f"missing key {key!r}")
    v = obs[key]
    if not isinstance(v, np.ndarray):
        raise BadRequest(f"{key}: expected an array, got {type(v).__name__}")
    if v.dtype.kind not in kinds:
        raise BadRequest(f"{key}: dtype {v.dtype} not allowed (kinds {kinds!r})")
    if v.shape != shape:
        raise BadRequest(f"{key}: shape {v.shape}, expected {shape}")
    return v


def parse_observation(obs, spec) -> tuple[PolicyObservation, int | None]:
    """A request dict → the runtime's PolicyObservation (+ the noise seed), or BadRequest."""
    if not isinstance(obs, dict):
        raise BadRequest(f"an observation must be a dict, got {type(obs).__name__}")
    unknown = sorted(str(k) for k in obs if k not in observation_keys(spec) and k != "noise_seed")
    if unknown:
        raise BadRequest(f"unknown keys {unknown}; expected {observation_keys(spec)}")
    state = _array(obs, "observation/state", (N_STATE,), "fi").astype(np.float32)
    if not np.all(np.isfinite(state)):
        raise BadRequest("observation/state is not finite")
    images = {}
    for c in spec.cameras:
        px = spec.image_px
        images[c] = np.array(_array(obs, f"observation/images/{c}", (px, px, 3), "u"), np.uint8)  # a writable copy
    prompt = obs.get("prompt")
    if not isinstance(prompt, str) or not prompt or len(prompt) > 1000:
        raise BadRequest("prompt must be a non-empty string (≤ 1000 characters)")
    t_s = obs.get("t_s", 0.0)
    if isinstance(t_s, np.generic):
        t_s = t_s.item()
    if not isinstance(t_s, (int, float)) or not math.isfinite(float(t_s)):
        raise BadRequest("t_s must be a finite number (seconds)")
    seed = obs.get("noise_seed")
    if isinstance(seed, np.generic):
        seed = seed.item()
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63):
        raise BadRequest("noise_seed must be a non-negative integer")
    hist = None
    if spec.force_source != "none":
        v = _array(obs, "observation/force_history", (FORCE_K, FORCE_CHANNELS), "fi").astype(np.float64)
        m = _array(obs, "observation/force_mask", (FORCE_K,), "bui").astype(bool)
        if not np.all(np.isfinite(v[m])):
            raise BadRequest("observation/force_history: non-finite values in samples marked valid")
        v = np.where(m[:, None], v, 0.0)
        hist = History(v, np.full(FORCE_K, np.nan), m, not m.any())
    memory = {}  # only the features the policy reads
    for name in spec.memory:
        v = _array(obs, f"observation/{name}", (1,), "fiub").astype(np.float64)
        if not (np.isfinite(v[0]) and 0.0 <= v[0] <= 1.0):
            raise BadRequest(f"observation/{name} must be in [0, 1]")
        memory[name] = float(v[0])
    o = PolicyObservation(
        float(t_s),
        0,
        state,
        prompt,
        images,
        interaction_gt=hist if spec.force_source == "gt" else None,
        interaction_est=hist if spec.force_source == "estimated" else None,
        memory=memory,
    )
    return o, seed


def request_from_observation(o: PolicyObservation, spec, noise_seed: int | None = None) -> dict:
    """The runtime's observation as a request dict (the client side of `parse_observation`)."""
    req = {"observation/state": o.state.astype(np.float32), "prompt": o.task_text, "t_s": float(o.t_s)}
    for c in spec.cameras:
        req[f"observation/images/{c}"] = o.images[c]
    if spec.force_source != "none":
        h = o.interaction_est if spec.force_source == "estimated" else o.interaction_gt
        req["observation/force_history"] = h.values.astype(np.float32)
        req["observation/force_mask"] = h.mask.astype(bool)
    for name in spec.memory:
        req[f"observation/{name}"] = np.array([o.memory.get(name, 0.0)], np.float32)  # absent: 0, as policy_batch
    if noise_seed is not None:
        req["noise_seed"] = int(noise_seed)
    return req


class PolicyServer:
    """openpi-protocol websocket server around a `LocalPolicy` (one inference at a time; each
    connection in its own thread, so a stalled client does not hold up the others)."""

    def __init__(self, policy, cfg: ServeConfig | None = None):
        self.policy, self.cfg = policy, cfg or ServeConfig()
        self.spec = policy.spec
        self.meta = metadata(self.spec)
        self._lock = threading.Lock()
        self._server = None
        self.n_served = 0
        self.n_refused = 0

    # ---- websockets hooks ------------------------------------------------------------------------
    def _process_request(self, conn, request):
        if request.path == "/healthz":
            return conn.respond(http.HTTPStatus.OK, "OK\n")
        if self.cfg.api_key:
            got = request.headers.get("Authorization", "")
            if not hmac.compare_digest(got.encode(), f"Api-Key {self.cfg.api_key}".encode()):
                return conn.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong API key\n")
        return None

    def _handle(self, conn) -> None:
        from openpi_client import msgpack_numpy
        from websockets.exceptions import ConnectionClosed

        packer = msgpack_numpy.Packer()
        try:
            conn.send(packer.pack(self.meta))
            while True:
                try:
                    frame = conn.recv(timeout=self.cfg.idle_timeout_s)
                except TimeoutError:
                    conn.close(1000, "idle")
                    return
                t0 = time.perf_counter()
                try:
                    if isinstance(frame, str):
                        raise BadRequest("expected a binary msgpack frame, got text")
                    try:
                        obs = msgpack_numpy.unpackb(frame)
                    except Exception as e:  # truncated or garbage msgpack, bad array headers
                        raise BadRequest(f"not a msgpack-numpy message: {type(e).__name__}: {e}") from e
                    o, seed = parse_observation(obs, self.spec)
                    t1 = time.perf_counter()
                    with self._lock:
                        actions = self.policy(o, noise_seed=seed)
                    t2 = time.perf_counter()
                except BadRequest as e:
                    self.n_refused += 1
                    conn.send(f"bad request: {e}")
                    conn.close(1008, "bad request")
                    return
                except Exception as e:  # the policy failed: say so, keep serving others
                    self.n_refused += 1
                    log.exception("inference failed")
                    conn.send(f"inference failed: {type(e).__name__}: {e}")
                    conn.close(1011, "inference failed")
                    return
                self.n_served += 1
                conn.send(
                    packer.pack(
                        {
                            "actions": np.asarray(actions, np.float32),
                            "server_timing": {"infer_ms": 1e3 * (t2 - t0), "parse_ms": 1e3 * (t1 - t0)},
                            "policy_timing": {"infer_ms": 1e3 * (t2 - t1)},
                        }
                    )
                )
        except ConnectionClosed:
            return

    # ---- lifecycle -----------------------------------------------------------------------------
    def start(self) -> PolicyServer:
        """Start serving in a background thread (returns once the socket listens)."""
        from websockets.sync.server import serve

        self._server = serve(
            self._handle,
            self.cfg.host,
            self.cfg.port,
            compression=None,
            max_size=self.cfg.max_message_bytes,
            process_request=self._process_request,
        )
        self.port = self._server.socket.getsockname()[1]
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True, name="fwbc-serve")
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        self.start()
        log.info("serving %s on ws://%s:%d", self.spec.policy_type, self.cfg.host, self.port)
        self._thread.join()

    def stop(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._thread.join(timeout=5)
            self._server = None


class RemotePolicy:
    """`infer(obs) -> (H, 16)` through a policy server, with openpi's own client
    (`openpi_client.websocket_client_policy.WebsocketClientPolicy`). The spec comes from the server's
    metadata. Per query a noise seed is sent (`seed · 100003 + query index`, as `LocalPolicy` draws
    it), so a remote rollout reproduces the local one."""

    rtc = False

    def __init__(self, url: str, api_key: str | None = None, seed: int = 0):
        from openpi_client.websocket_client_policy import WebsocketClientPolicy

        from fwbc.runtime.spec import PolicySpec

        self.client = WebsocketClientPolicy(url, api_key=api_key)
        m = self.client.get_server_metadata()
        self.spec = PolicySpec(
            policy_type=m["policy_type"],
            image_px=m["image_px"],
            cameras=tuple(m["cameras"]),
            state_dim=m["state_dim"],
            action_dim=m["action_dim"],
            chunk_size=m["action_horizon"],
            n_action_steps=m["n_action_steps"],
            fps=m["fps"],
            force_source=m["force"]["source"],
            memory=tuple(m.get("memory", ())),
        )
        self.seed, self.n_queries = seed, 0
        self.timings: list[dict] = []

    def reset(self) -> None:
        self.n_queries = 0

    def __call__(self, obs: PolicyObservation) -> np.ndarray:
        req = request_from_observation(obs, self.spec, noise_seed=self.seed * 100_003 + self.n_queries)
        self.n_queries += 1
        out = self.client.infer(req)
        self.timings.append({**out.get("server_timing", {})})
        return np.asarray(out["actions"], np.float64)
