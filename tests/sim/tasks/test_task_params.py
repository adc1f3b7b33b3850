"""Task parameters as data: every parameter documented with its range and limits, overrides fix or
rescale one without shifting the draws of the others, bad names and values are refused."""

import pytest

from fwbc.runtime.episode import start_task
from fwbc.runtime.tasks import make_task, sim_config_with, split_task_params
from fwbc.sim.tasks.base import Override


@pytest.mark.parametrize("name", ["door", "door_no_closer", "wipe", "pick_place"])
def test_every_parameter_is_documented_and_within_its_limits(name):
    task, _ = make_task(name, 3)
    for pname, p in task.PARAMS.items():
        lo, hi = p.range()
        assert p.unit and p.doc and p.limits[0] <= lo <= hi <= p.limits[1], pname
    task.base_start()
    assert set(task.values) == set(task.PARAMS)  # every parameter is used and recorded


def test_override_fixes_or_scales_one_value_and_leaves_the_other_draws_alone():
    plain, _ = make_task("door", 7)
    fixed, _ = make_task("door", 7, overrides=(Override.parse("wall_x_m=1.7"),))
    scaled, _ = make_task("door", 7, overrides=(Override.parse("closer_k_nm_per_rad=x2"),))
    assert fixed.wall_x == 1.7 and fixed.closer_k == plain.closer_k
    assert scaled.closer_k == pytest.approx(2 * plain.closer_k) and scaled.wall_x == plain.wall_x
    assert fixed.base_start() == plain.base_start() == scaled.base_start()
    const, _ = make_task("door", 7, overrides=(Override.parse("lever_k_nm_per_rad=5"),))
    assert const.lever_k_nm_per_rad == 5.0 and plain.lever_k_nm_per_rad == 3.5


def test_the_override_reaches_the_physics():
    task, _, sim, _, _ = start_task("door", 7, task_params=("closer_k_nm_per_rad=20", "sim.ground_friction=1.1"))
    hinge = sim.model.joint("door_hinge").id
    assert sim.model.jnt_stiffness[hinge] == pytest.approx(20.0) and task.values["closer_k_nm_per_rad"] == 20.0


@pytest.mark.parametrize(
    "spec, match",
    [
        ("closer_k=2", "unknown task parameter 'closer_k'; valid: .*closer_k_nm_per_rad"),
        ("closer_k_nm_per_rad=x100", "outside its limits"),
        ("wall_x_m=-3", "outside its limits"),
        ("sim.bogus=1", "unknown sim parameter 'sim.bogus'; valid: .*sim.wheel_kv_scale"),
        ("sim.wheel_kv_scale=x50", "outside the limits"),
    ],
)
def test_bad_names_and_values_are_refused_with_the_valid_names(spec, match):
    with pytest.raises(ValueError, match=match):
        start_task("door", 1, task_params=(spec,))


@pytest.mark.parametrize("spec", ["closer_k", "=2", "wall_x_m=abc", "wall_x_m=nan", "wall_x_m="])
def test_bad_syntax_is_refused(spec):
    with pytest.raises(ValueError, match="--task-param"):
        Override.parse(spec)


def test_sim_ranges_fixed_or_scaled():
    task_over, sim_over = split_task_params(["sim.wheel_kv_scale=1.2", "sim.ground_friction=x0.5", "wall_x_m=1.6"])
    assert [o.name for o in task_over] == ["wall_x_m"]
    cfg = sim_config_with(sim_over)
    assert cfg.randomisation.wheel_kv_scale == (1.2, 1.2)
    assert cfg.randomisation.ground_friction == pytest.approx((0.4, 0.6))


def test_sim_profile_travels_as_a_task_parameter():
    from fwbc.runtime.episode import _spec, start_task

    _, _, sim, _, _ = start_task("door", 1, task_params=("sim.profile=hard", "closer_k_nm_per_rad=x2"))
    assert sim.cfg.profile == "hard" and 1 <= sim.latency_ticks <= 2
    assert _spec(Override.parse("sim.profile=hard")) == "sim.profile=hard"  # as manifests record it
    _, _, sim, _, _ = start_task("door", 1)
    assert sim.cfg.profile == "default" and sim.latency_ticks == 0
    with pytest.raises(ValueError, match="unknown sim profile"):
        start_task("door", 1, task_params=("sim.profile=soft",))


def test_sensor_settings_fixed_or_scaled():
    from fwbc.runtime.episode import start_task

    specs = ("sim.sensors.latency_ticks=3", "sim.motor.tau_noise_frac=x2", "sim.sensors.gyro_noise_sd_rps=0.01")
    _, _, sim, _, _ = start_task("door", 1, task_params=specs)
    assert sim.latency_ticks == 3
    assert sim.cfg.motor.tau_noise_frac == pytest.approx(0.04)
    assert sim.cfg.sensors.gyro_noise_sd_rps == 0.01
    # the hard profile's own latency range can be scaled or fixed like any other setting
    cfg = sim_config_with(split_task_params(["sim.profile=hard", "sim.sensors.latency_ticks_max=x3"])[1])
    assert (cfg.sensors.latency_ticks, cfg.sensors.latency_ticks_max) == (1, 6)


@pytest.mark.parametrize(
    "spec, match",
    [
        ("sim.sensors.gyro_noise_sd_rps=-0.1", "outside its limits"),
        ("sim.sensors.latency_ticks=2.5", "whole number"),
        ("sim.sensors.latency_ticks=21", "outside its limits"),
        ("sim.sensors.latency_ticks_max=x2", "cannot be scaled"),  # unset (None) in the default profile
        ("sim.sensors.no_such_noise=1", "sim.sensors.gyro_noise_sd_rps"),  # the list of valid names
    ],
)
def test_bad_sensor_settings_are_refused(spec, match):
    with pytest.raises(ValueError, match=match):
        sim_config_with(split_task_params([spec])[1])


def test_latency_range_must_be_ordered():
    with pytest.raises(ValueError, match="below"):
        sim_config_with(split_task_params(["sim.sensors.latency_ticks=4", "sim.sensors.latency_ticks_max=2"])[1])
