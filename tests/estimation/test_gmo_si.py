"""GMO-SI: the identified model explains free-motion torque, and the observer tracks an external
torque as a first-order low-pass (ṙ = K_O (τ_ext − r))."""

import numpy as np
import pytest

from fwbc.data.stream import read_stream
from fwbc.estimation.features import free_motion_mask
from fwbc.estimation.gmo_si import GMOSI, identify
from fwbc.runtime.record import record
from fwbc.sim.config import SimConfig


@pytest.fixture(scope="module")
def gmo(tmp_path_factory):
    d = tmp_path_factory.mktemp("gmo")
    sts = [read_stream(record("excite", 8.0, s, d, progress=False).stream_path) for s in (1, 2)]
    return GMOSI(identify(sts, [free_motion_mask(s) for s in sts])), d


def test_identified_model_explains_free_motion(gmo):
    est, _ = gmo
    assert est.ident.rmse_nm < 0.3
    assert 20 <= est.ident.rank < 84  # fewer base parameters than regressor columns


def test_observer_tracks_a_push(gmo):
    est, d = gmo
    st = read_stream(record("push", 4.0, 5, d / "push", push_n=30.0, progress=False).stream_path)
    out = est.run(st)
    on = (st["t_s"] > 1.5) & (st["t_s"] < 2.9)  # settled part of the push
    err = np.abs(out["tau_ext_hat"][on] - st["gt_tau_ext"][on]).mean()
    assert err < 0.35 * np.abs(st["gt_tau_ext"][on]).mean()
    assert np.all(out["valid"])


def test_save_load(gmo, tmp_path):
    est, d = gmo
    st = read_stream(record("stand", 1.0, 0, d / "stand", progress=False).stream_path)
    again = GMOSI.load(est.save(tmp_path))
    np.testing.assert_allclose(again.run(st)["tau_ext_hat"], est.run(st)["tau_ext_hat"], atol=1e-9)


def test_ideal_sim_identification_is_near_exact(tmp_path):
    cfg = SimConfig.ideal()
    sts = [read_stream(record("excite", 8.0, 1, tmp_path, config=cfg, progress=False).stream_path)]
    ident = identify(sts, [free_motion_mask(s) for s in sts])
    assert ident.rmse_nm < 0.12
