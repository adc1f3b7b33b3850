"""Temporal ensembling in the runtime: a chunk every frame, the executed arm targets average the
overlapping chunks, so their biggest frame-to-frame step is smaller than with plain chunk switches."""

import numpy as np
import pytest

from fwbc.runtime.episode import rollout
from fwbc.runtime.log import executed_frame_steps_rad


def test_temporal_ensemble_smooths_the_executed_targets(tmp_path):
    kw = dict(compensation="gt", latency_ms=50, max_seconds=2.5)
    plain = rollout("tiny_gt", "door", 11, tmp_path / "plain", **kw)
    ens = rollout("tiny_gt", "door", 11, tmp_path / "ens", temporal_ensemble=0.01, **kw)
    assert ens["temporal_ensemble"] == 0.01 and plain["temporal_ensemble"] is None
    assert ens["query"]["n"] > 3 * plain["query"]["n"]  # asked every frame, not every 8
    s_plain, s_ens = executed_frame_steps_rad(plain["frames"]), executed_frame_steps_rad(ens["frames"])
    assert np.all(np.isfinite(s_ens)) and len(s_ens) == len(s_plain)
    assert np.percentile(s_ens, 95) < np.percentile(s_plain, 95)
    with pytest.raises(ValueError, match="one of RTC and temporal"):
        rollout("tiny_gt", "door", 11, tmp_path / "x", rtc=True, temporal_ensemble=0.01, **kw)
