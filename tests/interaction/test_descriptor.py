import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fwbc.interaction.descriptor import ContactDescriptor, contact_descriptor_batch

finite_or_not = st.one_of(st.floats(-50, 50), st.just(np.nan), st.just(np.inf))


@given(
    arrays(np.float64, st.tuples(st.integers(1, 40), st.just(6)), elements=finite_or_not),
    st.lists(st.integers(0, 2), min_size=40, max_size=40),
)
def test_streaming_equals_batch(tau, episodes):
    ep = np.sort(np.array(episodes[: len(tau)]))
    d_batch, ok_batch = contact_descriptor_batch(tau, ep)
    cd = ContactDescriptor()
    for i in range(len(tau)):
        if i > 0 and ep[i] != ep[i - 1]:
            cd.reset()
        d, ok = cd.step(tau[i])
        assert ok == ok_batch[i]
        np.testing.assert_allclose(d, d_batch[i], rtol=1e-12, atol=1e-12, equal_nan=True)


def test_first_sample_and_definition():
    cd = ContactDescriptor()
    d0, ok = cd.step(np.array([3.0, 4.0, 0, 0, 0, 0]))
    assert ok and np.allclose(d0, [5.0, 0.0])  # first sample: Δs = 0
    d1, _ = cd.step(np.array([0, 0, 0, 0, 0, 12.0]))
    assert np.allclose(d1, [12.0, 7.0])
    bad, ok = cd.step(np.array([np.nan, 0, 0, 0, 0, 0]))
    assert not ok and np.all(np.isnan(bad))
    d2, _ = cd.step(np.zeros(6))
    assert np.allclose(d2, [0.0, 0.0])  # restart after an invalid sample


def test_wrong_shape_is_an_error():
    import pytest

    with pytest.raises(ValueError, match="shape"):
        ContactDescriptor().step(np.zeros(7))
