"""The checkpoint is the one source of what a policy expects; a mismatch is refused clearly."""

import dataclasses

import pytest

from fwbc.policy.train import load_policy
from fwbc.runtime.spec import PolicySpec, PolicySpecError, check_compatible


def test_shipped_checkpoint_spec_and_mismatches():
    policy, _, _ = load_policy("tiny_none")
    spec = PolicySpec.from_config(policy.config)
    assert spec.image_px == 64 and spec.cameras == ("base", "hand", "third")
    assert (spec.state_dim, spec.action_dim, spec.fps, spec.force_source) == (16, 16, 15, "none")
    check_compatible(spec, 64)
    with pytest.raises(PolicySpecError, match="trained on 64 px images, the loop was asked for 96 px"):
        check_compatible(spec, 96)
    with pytest.raises(PolicySpecError, match="state has 12 dims"):
        check_compatible(dataclasses.replace(spec, state_dim=12))
    with pytest.raises(PolicySpecError, match="cameras \\['wrist2'\\]"):
        check_compatible(dataclasses.replace(spec, cameras=("base", "wrist2")))
