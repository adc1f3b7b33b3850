"""The ground truth through the sensor model, as `fwbc estimator run --estimator gt_sensor` reads it."""

import numpy as np


def test_ground_truth_through_sensor_pairs_each_reading_with_its_measurement_instant():
    """With sensing latency a row holds a reading measured `lat` ticks before the row was logged; the
    reference for it is the one logged at that instant (row k − lat), not the row's own."""
    from fwbc.estimation.replay import gt_sensor_run

    n, lat = 50, 2
    ref = np.sin(np.arange(n) / 5.0)[:, None] * np.ones(6)  # the noise-free reading at each loop tick
    t_s = np.maximum(np.arange(n) - lat, 0) / 200.0  # measurement time of each row's sample
    meas = ref[np.maximum(np.arange(n) - lat, 0)]  # the reading itself: measured at t_s, no noise
    st = {"t_s": t_s, "oracle_tau_free_meas": ref, "arm_tau_meas": meas}
    np.testing.assert_allclose(gt_sensor_run(st)["tau_ext_hat"], 0.0, atol=1e-12)
    st0 = {"t_s": np.arange(n) / 200.0, "oracle_tau_free_meas": ref, "arm_tau_meas": ref - 1.0}  # no latency
    np.testing.assert_allclose(gt_sensor_run(st0)["tau_ext_hat"], 1.0)
