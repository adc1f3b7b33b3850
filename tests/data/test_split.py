"""The one held-out split: disjoint and complete, sized by its rule, deterministic per name."""

import numpy as np
import pytest

from fwbc.data.split import SPLITS, SplitRule, heldout_split


@pytest.mark.parametrize("name", list(SPLITS))
@pytest.mark.parametrize("n", [0, 1, 2, 3, 10, 60, 75, 135])
def test_splits_partition_the_episodes(name, n):
    train, test = heldout_split(n, name)
    assert sorted(train + test) == list(range(n)) and not set(train) & set(test)
    assert train == sorted(train) and test == sorted(test)
    assert (len(test) >= 1) == (n >= 2) and (n < 2 or len(train) >= 1)
    assert heldout_split(n, name) == (train, test)  # deterministic


def test_rules_hold_out_what_they_say():
    assert heldout_split(75, "estimator")[1] == list(range(50, 75))  # the last 25
    assert heldout_split(30, "estimator")[1] == list(range(20, 30))  # at most a third
    assert heldout_split(60, "policy")[1] == list(range(48, 60))  # the last 20 %
    _, test = heldout_split(135, "compensation")  # 25 %, a seeded draw
    assert len(test) == 34 and test == sorted(int(i) for i in np.random.default_rng(0).permutation(135)[:34])
    with pytest.raises(ValueError, match="either a fraction or a count"):
        heldout_split(10, SplitRule())
