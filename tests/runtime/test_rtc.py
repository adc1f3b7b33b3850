"""Real-time chunking (LeRobot's RTC guidance) in the runtime: with a 200 ms policy, the action the
robot gets when a new chunk takes over stays close to what the previous chunk was doing."""

from fwbc.runtime.episode import rollout
from fwbc.runtime.log import chunk_switch_jumps_rad as switch_jumps_rad


def test_rtc_removes_the_jump_at_chunk_switches(tmp_path):
    kw = dict(compensation="gt", latency_ms=200, max_seconds=2.5)
    plain = rollout("tiny_gt", "door", 11, tmp_path / "plain", **kw)
    rtc = rollout("tiny_gt", "door", 11, tmp_path / "rtc", rtc=True, **kw)
    assert rtc["rtc"] and not plain["rtc"]
    j_plain, j_rtc = switch_jumps_rad(plain["frames"]), switch_jumps_rad(rtc["frames"])
    assert len(j_rtc) >= 3
    assert j_rtc.mean() < 0.3 * j_plain.mean()
