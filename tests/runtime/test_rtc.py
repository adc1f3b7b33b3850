"""Real-time chunking (LeRobot's RTC guidance) in the runtime: with a 200 ms policy, the action the
robot gets when a new chunk takes over stays close to what the previous chunk was doing."""

import numpy as np

from fwbc.runtime.episode import rollout


def switch_jumps_rad(frames_path) -> np.ndarray:
    fr = np.load(frames_path)
    a, t_obs, t_ready = fr["chunk_actions"], fr["chunk_t_obs_s"], fr["chunk_t_ready_s"]
    steps = np.arange(a.shape[1])
    out = []
    for i in range(1, len(a)):  # the arm targets of the old and the new chunk at the switch time
        old = [np.interp((t_ready[i] - t_obs[i - 1]) * 15, steps, a[i - 1][:, j]) for j in range(6)]
        new = [np.interp((t_ready[i] - t_obs[i]) * 15, steps, a[i][:, j]) for j in range(6)]
        out.append(np.abs(np.subtract(new, old)).sum())
    return np.array(out)


def test_rtc_removes_the_jump_at_chunk_switches(tmp_path):
    kw = dict(compensation="gt", latency_ms=200, max_seconds=2.5)
    plain = rollout("tiny_gt", "door", 11, tmp_path / "plain", **kw)
    rtc = rollout("tiny_gt", "door", 11, tmp_path / "rtc", rtc=True, **kw)
    assert rtc["rtc"] and not plain["rtc"]
    j_plain, j_rtc = switch_jumps_rad(plain["frames"]), switch_jumps_rad(rtc["frames"])
    assert len(j_rtc) >= 3
    assert j_rtc.mean() < 0.3 * j_plain.mean()
