import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwbc.interaction.buffer import BufferConfig, InteractionBuffer, histories_at

CFG = BufferConfig(k=13, capacity=64, stale_after_s=0.025)


@st.composite
def streams(draw):
    n = draw(st.integers(0, 120))
    gaps = draw(st.lists(st.sampled_from([0.005, 0.005, 0.005, 0.01, 0.04]), min_size=n, max_size=n))
    t = np.cumsum(gaps) if n else np.zeros(0)
    vals = draw(
        st.lists(st.tuples(st.one_of(st.floats(0, 100), st.just(np.nan)), st.floats(-10, 10)), min_size=n, max_size=n)
    )
    queries = draw(st.lists(st.floats(-0.01, float(t[-1]) + 0.1 if n else 0.1), min_size=1, max_size=8))
    return t, np.array(vals, dtype=float).reshape(n, 2), np.array(queries)


@settings(max_examples=150, deadline=None)
@given(streams())
def test_causal_and_never_changed_by_later_samples(data):
    t, v, queries = data
    buf = InteractionBuffer(CFG)
    answers = {}
    for i in range(len(t)):
        buf.append(t[i], v[i])
        for q in queries:
            try:
                h = buf.history_at(q)
            except ValueError:
                continue  # reaches back past the ring: refused, never answered differently
            real = ~np.isnan(h.t_s)
            assert np.all(h.t_s[real] <= q)  # never a sample later than the query
            assert np.all(np.diff(h.t_s[real]) > 0)
            assert not np.any(h.mask & ~real)
            assert np.all(np.isfinite(h.values)) and np.all(h.values[~h.mask] == 0)
            if q < t[i]:  # every sample from here on is later than q: the answer must not change
                if q in answers:
                    np.testing.assert_array_equal(answers[q].values, h.values)
                    np.testing.assert_array_equal(answers[q].mask, h.mask)
                answers[q] = h


@settings(max_examples=100, deadline=None)
@given(streams())
def test_batch_twin_equals_streaming(data):
    t, v, queries = data
    queries = queries[queries >= (t[-1] if len(t) else 0.0)]
    big = BufferConfig(k=CFG.k, capacity=max(len(t), CFG.k) + 1, stale_after_s=CFG.stale_after_s)
    buf = InteractionBuffer(big)
    for i in range(len(t)):
        buf.append(t[i], v[i])
    bv, bm, bs = histories_at(t, v, queries, big)
    for j, q in enumerate(queries):
        h = buf.history_at(q)
        np.testing.assert_array_equal(h.values, bv[j])
        np.testing.assert_array_equal(h.mask, bm[j])
        assert h.stale == bs[j]


def test_padding_staleness_nan_and_order():
    buf = InteractionBuffer(CFG)
    h = buf.history_at(1.0)
    assert h.stale and not h.any_valid and h.values.shape == (13, 2)
    for i in range(5):
        buf.append(0.005 * i, [float(i), 1.0])
    h = buf.history_at(0.02)
    assert h.mask.sum() == 5 and not h.mask[:8].any()  # padded at the front
    assert np.allclose(h.values[-5:, 0], [0, 1, 2, 3, 4])
    assert buf.history_at(0.02 + 0.03).stale  # newest is 30 ms old
    assert not buf.append(0.025, [np.nan, 0.0])  # stored, masked, counted
    assert buf.n_rejected_nonfinite == 1
    assert not buf.history_at(0.025).mask[-1]
    with pytest.raises(ValueError, match="not after"):
        buf.append(0.01, [1.0, 0.0])
    with pytest.raises(ValueError, match="not finite"):
        buf.append(np.nan, [1.0, 0.0])
    with pytest.raises(ValueError, match="shape"):
        buf.append(1.0, [1.0, 0.0, 3.0])


def test_dropped_samples_refuse_old_queries():
    buf = InteractionBuffer(BufferConfig(k=13, capacity=20))
    for i in range(100):
        buf.append(0.005 * i, [1.0, 0.0])
    buf.history_at(0.005 * 99)
    with pytest.raises(ValueError, match="dropped"):
        buf.history_at(0.005 * 85)
