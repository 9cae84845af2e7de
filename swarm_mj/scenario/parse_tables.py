"""[planner], [controller], [airframe], [environment], [sensors] and [[faults]]: one parser each."""

from __future__ import annotations

import math
from typing import Any

from swarm_mj.controllers.planning.planner_config import KINDS as PLANNER_KINDS
from swarm_mj.controllers.planning.planner_config import PlannerConfig
from swarm_mj.limits import MAX_WIND_MPS
from swarm_mj.names import Controller, values
from swarm_mj.scenario.readers import MISSING, Reader, describe
from swarm_mj.scenario.specs import ROTOR_NAMES, FaultSpec
from swarm_mj.loop.sensor_noise import SensorNoise

CONTROLLER_KEYS = ("kind",)
AIRFRAME_KEYS = ("model",)
FAULT_KEYS = ("uav", "rotor", "t_s", "efficiency")
ENV_KEYS = ("wind_mps", "turbulence", "turbulence_intensity")
# [sensors] key -> (SensorNoise field, factor to SI); the accepted ranges are in swarm_mj.limits
SENSOR_KEYS = {
    "position_noise_m": ("position_m", 1.0),
    "velocity_noise_mps": ("velocity_mps", 1.0),
    "attitude_noise_deg": ("attitude_rad", math.pi / 180.0),
    "gyro_noise_dps": ("gyro_rads", math.pi / 180.0),
}


def parse_planner(r: Reader, planner: dict, cruise_speed_mps: float) -> tuple[str, tuple, PlannerConfig | None]:
    """The planner kind, the other keys (raw, in file order) and, for a built-in kind, its checked config."""
    kind = r.plugin_name(planner.get("kind", "improved"), "planner.kind", PLANNER_KINDS, "swarm_mj.planners")
    params = tuple((k, v) for k, v in planner.items() if k != "kind")
    planner_cfg = None  # a plug-in's buffers are its own
    if kind in PLANNER_KINDS:  # a plug-in's keys are its factory's to check (swarm_mj.plugins)
        try:  # checked at load, so that every command (run, export, sweep) refuses the same bad key
            planner_cfg = PlannerConfig.from_mapping(kind, dict(params), cruise_speed_mps)
        except (KeyError, TypeError, ValueError) as e:
            raise r.fail(None, str(e.args[0] if e.args else e)) from None
        for k, v in params:  # keys, types and lower bounds are the planner's to check; magnitudes are ours
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                r.in_range(v, f"planner.{k}")
    return kind, params, planner_cfg


def parse_controller(r: Reader, ctl: dict) -> str | None:
    r.check_keys(ctl, "controller", CONTROLLER_KEYS, "[controller]")
    if "kind" not in ctl:
        return None
    return r.plugin_name(ctl["kind"], "controller.kind", values(Controller), "swarm_mj.controllers")


def parse_airframe(r: Reader, af: dict) -> str:
    r.check_keys(af, "airframe", AIRFRAME_KEYS, "[airframe]")
    return r.airframe_model(af.get("model", "x2"))


def parse_environment(r: Reader, env: dict) -> tuple[float, float, float]:
    """The steady wind; the turbulence keys are swarm_mj.loop.disturbances'."""
    r.check_keys(env, "environment", ENV_KEYS, "[environment]")
    wind = r.vector(env.get("wind_mps", [0.0, 0.0, 0.0]), "environment.wind_mps", 3)
    if math.hypot(*wind) > MAX_WIND_MPS:
        raise r.fail("environment.wind_mps", f"wind of {math.hypot(*wind):.1f} m/s is beyond the airframe's "
                     f"{MAX_WIND_MPS:g} m/s (expected a smaller [x, y, z] in m/s)")
    return wind  # type: ignore[return-value]


def parse_sensors(r: Reader, sensors: dict) -> SensorNoise:
    r.check_keys(sensors, "sensors", tuple(SENSOR_KEYS), "[sensors]")
    noise = {}
    for key, (field_name, factor) in SENSOR_KEYS.items():
        noise[field_name] = r.number(sensors.get(key, 0.0), f"sensors.{key}", nonneg=True) * factor
    return SensorNoise(**noise)


def parse_faults(r: Reader, raw_faults: Any, n: int) -> tuple[FaultSpec, ...]:
    """[[faults]], in time order."""
    if not isinstance(raw_faults, list):
        raise r.fail("faults", f"expected an array of tables ([[faults]]), got {describe(raw_faults)}")
    return tuple(sorted((parse_fault(r, f, i, n) for i, f in enumerate(raw_faults)), key=lambda f: f.t_s))


def parse_fault(r: Reader, t: Any, i: int, n: int) -> FaultSpec:
    key = f"faults[{i}]"
    t = r.table(t, key)
    r.check_keys(t, key, FAULT_KEYS, "[[faults]]")
    uav = r.integer(r.get(t, key, "uav", MISSING), f"{key}.uav", minimum=1)
    if uav > n:
        raise r.fail(f"{key}.uav", f"there is no UAV{uav}: the swarm has {n} (expected 1..{n})")
    rotor = r.choice(r.get(t, key, "rotor", MISSING), f"{key}.rotor", ROTOR_NAMES)
    t_s = r.number(r.get(t, key, "t_s", MISSING), f"{key}.t_s", nonneg=True)
    eff = r.number(r.get(t, key, "efficiency", MISSING), f"{key}.efficiency", nonneg=True)
    return FaultSpec(uav, rotor, t_s, eff)
