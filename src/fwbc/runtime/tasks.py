"""Task names → (task, scripted operator): the one registry `collect`, `rollout` and the env use."""

from __future__ import annotations

import dataclasses

from fwbc.sim.config import SENSOR_SETTINGS, Randomisation, SimConfig, sim_profile
from fwbc.sim.tasks.base import Override, Task, TaskParams
from fwbc.sim.tasks.door import Door, DoorNoCloser
from fwbc.sim.tasks.pick_place import PickPlace
from fwbc.sim.tasks.recording import Recording
from fwbc.sim.tasks.wipe import Wipe
from fwbc.teleop.door import DoorOperator
from fwbc.teleop.operator import Operator
from fwbc.teleop.pick_place import PickPlaceOperator
from fwbc.teleop.scenario import ScenarioOperator
from fwbc.teleop.wipe import WipeOperator

TASKS = ("door", "door_no_closer", "wipe", "pick_place", "excite", "calib", "touch")
MANIPULATION_TASKS = ("door", "door_no_closer", "wipe", "pick_place")


# `sim.FIELD`: a randomisation range (SimConfig.randomisation) or a sensor setting (SENSOR_SETTINGS)
SIM_PREFIX = "sim."
SIM_SCALE_LIMITS = (0.05, 10.0)
PROFILE_PARAM = "sim.profile"  # `--sim-profile NAME` (fwbc.sim.config.PROFILES) travels as this task parameter


def split_task_params(specs) -> tuple[tuple[Override, ...], tuple[Override, ...]]:
    """`NAME=VALUE` / `NAME=xK` specs → (task overrides, sim overrides); bad syntax is refused here,
    unknown names when the task (or the sim config) is built."""
    parsed = tuple(Override.parse(x) if isinstance(x, str) else x for x in specs)
    return tuple(o for o in parsed if not o.name.startswith(SIM_PREFIX)), tuple(
        o for o in parsed if o.name.startswith(SIM_PREFIX)
    )


def sim_config_with(overrides: tuple[Override, ...], config: SimConfig | None = None) -> SimConfig:
    """The sim config of the profile (`sim.profile=NAME`, default `default`) with randomisation ranges
    fixed (`sim.F=v`: both ends v) or scaled (`sim.F=xK`)."""
    profiles = [o for o in overrides if o.name == PROFILE_PARAM]
    if len(profiles) > 1:
        raise ValueError(f"{PROFILE_PARAM} given {len(profiles)} times")
    if profiles and config is not None and config.profile != profiles[0].value:
        raise ValueError(f"{PROFILE_PARAM}={profiles[0].value} contradicts the given config ({config.profile})")
    cfg = config or sim_profile(str(profiles[0].value) if profiles else "default")
    overrides = tuple(o for o in overrides if o.name != PROFILE_PARAM)
    if not overrides:
        return cfg
    rnd = cfg.randomisation
    ranges = [f.name for f in dataclasses.fields(Randomisation) if isinstance(getattr(rnd, f.name), tuple)]
    new = {}
    settings: dict[str, dict] = {"sensors": {}, "motor": {}}
    for o in overrides:
        name = o.name.removeprefix(SIM_PREFIX)
        if name in SENSOR_SETTINGS:
            group, fld = name.split(".")
            settings[group][fld] = _sensor_value(o, getattr(getattr(cfg, group), fld))
            continue
        if name not in ranges:
            valid = [SIM_PREFIX + r for r in (*ranges, *SENSOR_SETTINGS)]
            raise ValueError(f"unknown sim parameter {o.name!r}; valid: {', '.join(valid)}")
        lo, hi = new.get(name, getattr(rnd, name))
        lo, hi = (lo * o.value, hi * o.value) if o.scale else (o.value, o.value)
        if not (SIM_SCALE_LIMITS[0] <= lo <= hi <= SIM_SCALE_LIMITS[1]):
            raise ValueError(f"{o.name}: range ({lo:g}, {hi:g}) outside the limits {SIM_SCALE_LIMITS} (multipliers)")
        new[name] = (lo, hi)
    sensors = dataclasses.replace(cfg.sensors, **settings["sensors"])
    if sensors.latency_ticks_max is not None and sensors.latency_ticks_max < sensors.latency_ticks:
        raise ValueError(
            f"{SIM_PREFIX}sensors.latency_ticks_max = {sensors.latency_ticks_max} is below "
            f"latency_ticks = {sensors.latency_ticks}"
        )
    return dataclasses.replace(
        cfg,
        randomisation=dataclasses.replace(rnd, **new),
        sensors=sensors,
        motor=dataclasses.replace(cfg.motor, **settings["motor"]),
    )


def _sensor_value(o: Override, current):
    """A sensor setting fixed (`=V`) or scaled (`=xK`, of the profile's value), inside its limits;
    integer settings (counts, ticks) must come out whole."""
    name = o.name.removeprefix(SIM_PREFIX)
    unit, (lo, hi) = SENSOR_SETTINGS[name]
    if o.scale and current is None:
        raise ValueError(f"{o.name}: unset in this profile, so it cannot be scaled; give a value")
    v = current * o.value if o.scale else o.value
    if not lo <= v <= hi:
        raise ValueError(f"{o.name} = {v:g} {unit} is outside its limits [{lo:g}, {hi:g}]")
    if name.endswith(("_ticks", "_ticks_max", "_per_rev")):  # the integer settings
        if abs(v - round(v)) > 1e-9:
            raise ValueError(f"{o.name} = {v:g}: must be a whole number of {unit}")
        return int(round(v))
    return float(v)


def make_task(
    name: str, seed: int, episode: int = 0, variant: str = "", overrides: tuple[Override, ...] = ()
) -> tuple[Task, type[Operator]]:
    p = TaskParams(seed=seed, variant=variant, overrides=tuple(overrides))
    if name == "pick_place":
        return PickPlace(p), PickPlaceOperator
    if name == "wipe":
        return Wipe(dataclasses.replace(p, variant=variant or "id")), WipeOperator
    if name == "door":
        return Door(p), DoorOperator
    if name == "door_no_closer":
        return DoorNoCloser(p), DoorOperator
    if name == "excite":
        return Recording(p, "excite", 20.0), ScenarioOperator
    if name == "calib":  # the paper's 0.36 / 0.72 kg alternating, or any mass given as the variant
        mass = float(variant) if variant else (0.36, 0.72)[episode % 2]
        return Recording(p, "payload", 12.0, payload_kg=mass), ScenarioOperator
    if name == "touch":
        return Recording(p, "touch", 12.0), ScenarioOperator
    raise ValueError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
