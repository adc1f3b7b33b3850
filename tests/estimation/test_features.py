import numpy as np

from fwbc.estimation.features import free_motion_mask


def _stream(n=40, contact=slice(15, 20), payload_at=None):
    phase = np.array(["free"] * n, dtype=object)
    phase[contact] = "touch"
    payload = np.zeros(n)
    if payload_at is not None:
        payload[payload_at] = 0.72
    return {"phase": phase, "payload_kg": payload}


def test_the_mask_dilates_the_labelled_contact_on_each_side():
    masked = ~free_motion_mask(_stream(), dilate_ticks=3)
    assert np.flatnonzero(masked).tolist() == list(range(12, 23))


def test_the_dilation_after_a_contact_is_set_on_its_own():
    before_only = ~free_motion_mask(_stream(), dilate_ticks=3, dilate_after_ticks=0)
    assert np.flatnonzero(before_only).tolist() == list(range(12, 20))
    after_only = ~free_motion_mask(_stream(), dilate_ticks=0, dilate_after_ticks=4)
    assert np.flatnonzero(after_only).tolist() == list(range(15, 24))


def test_the_mask_holds_at_the_episode_edges_and_masks_a_held_payload():
    st = _stream(n=12, contact=slice(0, 2), payload_at=slice(10, 12))
    masked = ~free_motion_mask(st, dilate_ticks=2, dilate_after_ticks=1)
    # contact 0–1 plus one after; payload 10–11 plus two before
    assert np.flatnonzero(masked).tolist() == [0, 1, 2, 8, 9, 10, 11]
    assert free_motion_mask(_stream(contact=slice(0, 0))).all()
