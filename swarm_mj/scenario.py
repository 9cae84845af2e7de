"""Scenario files (TOML) loaded into validated, frozen dataclasses, and resolved per seed.

`load_scenario` parses and validates a file once, at the edge (docs/contracts.md, section 1): every
problem is an `InputError` naming the file, the dotted key (`obstacles[2].radius`) and what is
expected. `resolve` turns a scenario and a seed into a `Layout`: the random obstacles drawn, the
jittered start positions, the goal slots and the `ObstacleField` the planner and metrics query.

Units are SI (m, s, m/s); the world frame is x east, y north, z up, ground at z = 0.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from controllers.planning.formation import PAPER_TREE, formation_slots
from controllers.planning.obstacles import ObstacleField
from controllers.planning.planner_config import KINDS as PLANNER_KINDS
from controllers.planning.planner_config import L_SAFE_M as SAFE_SEPARATION_M
from controllers.planning.planner_config import PlannerConfig
from swarm_mj.errors import InputError
from swarm_mj.limits import (CEILING_MARGIN_M, MAX_ALTITUDE_M, MAX_NAME_CHARS, MAX_OBSTACLES, MAX_UAVS, RANGES,
                             check_memory, range_of)
from swarm_mj.resources import data_dir
from swarm_mj.sensor_noise import SensorNoise

SCENARIO_DIR = data_dir("scenarios")  # the shipped scenarios (package data when installed: swarm_mj.resources)

MIN_DURATION_S = RANGES["duration_s"].lo  # a run is at least a few planner ticks
MAX_DURATION_S = RANGES["duration_s"].hi  # a run's log is allocated up front: about 40 MB an hour for five UAVs
UAV_RADIUS_M = 0.4  # least clearance of a UAV centre from any obstacle surface or the ground
DEFAULT_FORMATION: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0),
    (-1.0, 1.0, 0.0),
    (-1.0, -1.0, 0.0),
    (-2.0, 2.0, 0.0),
    (-2.0, -2.0, 0.0),
)
DEFAULT_PARENTS: tuple[int, ...] = PAPER_TREE  # the paper's tree for the default V
RANDOM_SHAPES = ("cylinder", "box")
_NAME_RE = re.compile(r"[a-z0-9_-]+")
_MAX_CANDIDATES_PER_OBSTACLE = 100  # rejection-sampling budget: tries per random obstacle
_MIN_CANDIDATES = 2000
_BATCH = 256  # candidates drawn at a time (deterministic: always whole batches)


# ---------------------------------------------------------------------------------------------
# Dataclasses
@dataclass(frozen=True)
class CylinderSpec:
    """A vertical column standing on the ground (base at z = 0, top at `height`)."""

    name: str
    center: tuple[float, float]  # [x, y] m
    radius: float  # m
    height: float  # m


@dataclass(frozen=True)
class BoxSpec:
    """A box; `size` are half-extents (as MuJoCo's box), yawed about +z."""

    name: str
    center: tuple[float, float, float]  # m
    size: tuple[float, float, float]  # half-extents, m
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class SphereSpec:
    name: str
    center: tuple[float, float, float]  # m
    radius: float  # m


ObstacleSpec = CylinderSpec | BoxSpec | SphereSpec


@dataclass(frozen=True)
class RandomObstaclesSpec:
    """A random field drawn from the run's seed (see `resolve`)."""

    count: int
    shape: str  # "cylinder" or "box"
    region: tuple[tuple[float, float], tuple[float, float]]  # ((xmin, ymin), (xmax, ymax)) of centres, m
    radius: tuple[float, float]  # uniform range, m (boxes: half-extent range in x and y)
    height: float  # m (boxes: full height; they stand on the ground)
    min_gap_m: float  # least gap between obstacle footprints
    keep_clear_m: float  # least distance from any start or goal slot to an obstacle surface


@dataclass(frozen=True)
class SwarmSpec:
    start: tuple[float, float, float]  # leader start, m
    goal: tuple[float, float, float]  # leader goal, m
    formation: tuple[tuple[float, float, float], ...]  # (n, 3) offsets in the formation frame, m
    parents: tuple[int, ...]  # (n,) parent UAV number (1-based), 0 for the leader
    start_jitter_m: float
    goal_tolerance_m: float
    cruise_speed_mps: float

    @property
    def n_uav(self) -> int:
        return len(self.formation)

    @property
    def heading(self) -> float:
        """Formation heading, rad: the direction from start to goal on the ground plane."""
        return math.atan2(self.goal[1] - self.start[1], self.goal[0] - self.start[0])


@dataclass(frozen=True)
class FaultSpec:
    """From t_s on, rotor `rotor` of UAV `uav` (1-based) gives `efficiency` times its commanded thrust."""

    uav: int
    rotor: str  # "fl", "fr", "rl" or "rr"
    t_s: float
    efficiency: float  # 0 (rotor lost) .. 1 (healthy)


ROTOR_NAMES = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration_s: float
    seed: int
    swarm: SwarmSpec
    obstacles: tuple[ObstacleSpec, ...]  # explicit obstacles, named obstacle_00, obstacle_01, ...
    random_obstacles: RandomObstaclesSpec | None
    planner_kind: str  # "improved" (default) or "traditional"
    planner_params: tuple[tuple[str, object], ...]  # the other keys of [planner], raw, in file order
    path: Path | None
    wind_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [environment] steady wind, world frame, m/s
    sensor_noise: SensorNoise = SensorNoise()  # [sensors] estimate errors seen by the flight software
    faults: tuple[FaultSpec, ...] = ()  # [[faults]] motor faults, in time order
    randomize: Any = None  # [randomize]: per-seed map ranges (swarm_mj.randomize.RandomizeSpec)
    controller: str | None = None  # [controller] kind: a built-in or plug-in name (None: cascade)
    airframe: str = "x2"  # [airframe] model: a shipped model's name, or the resolved path of a parameter file
    # the tables and keys as read (the file's TOML, or from_dict's dict): swarm_mj.resolved writes the
    # scenario as flown from it into the run folder
    source: Any = dataclasses.field(default=None, compare=False, repr=False)
    turbulence: Any = None  # [environment] turbulence (swarm_mj.disturbances.TurbulenceSpec)
    mismatch: Any = None  # [mismatch] (swarm_mj.disturbances.MismatchSpec)
    comms: Any = None  # [comms] (swarm_mj.disturbances.CommsSpec)

    @classmethod
    def from_dict(cls, data: dict, origin: str = "scenario dict") -> "Scenario":
        """A scenario built in Python: the TOML file's tables and keys as a dict, with the same checks."""
        return scenario_from_dict(data, origin)


@dataclass(frozen=True, eq=False)  # eq=False: holds arrays
class Layout:
    """A scenario resolved for one seed."""

    scenario: Scenario
    seed: int
    # Explicit first, then the random ones, stably grouped by kind (cylinders, boxes, spheres) so
    # that obstacles[j] is column j of `field` (ObstacleField stores kinds in that order).
    obstacles: tuple[ObstacleSpec, ...]
    field: ObstacleField  # same order; names = the specs' names
    start_positions: np.ndarray  # (n, 3) m, hover start of each UAV (slot at start + jitter)
    goal_slots: np.ndarray  # (n, 3) m, each UAV's formation slot at the goal
    heading: float  # rad


# ---------------------------------------------------------------------------------------------
# Public functions
def load_scenario(ref: str | Path) -> Scenario:
    """Load and validate a scenario: a path to a .toml file, or the name of a shipped scenario.

    Raises InputError (file, dotted key, what is wrong) for any bad input, including a random field
    that cannot be placed for the scenario's default seed.
    """
    path = _locate(ref)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except RecursionError:
        raise _too_deep(path) from None
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text (a scenario file is TOML, UTF-8 encoded)", file=path) from None
    except ValueError as exc:  # TOMLDecodeError, and tomllib's own int() of a number over 4300 digits
        raise InputError(f"TOML syntax error: {exc}", file=path) from None
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=path) from None
    try:
        scenario = replace(_Parser(path).scenario(data), source=data)
    except RecursionError:
        raise _too_deep(path) from None
    resolve(scenario)  # the random field for the default seed must be placeable
    return scenario


def _too_deep(path: Path) -> InputError:
    return InputError("arrays or inline tables are nested too deeply (a scenario nests at most 3 levels: "
                      "swarm.formation is an array of [x, y, z] rows)", file=path)


def scenario_from_dict(data: dict, origin: str = "scenario dict") -> Scenario:
    """Validate a dict laid out as a scenario file (tuples and NumPy arrays accepted where TOML has
    arrays). Raises InputError naming `origin` and the key, as for a file."""
    def plain(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v.item() if isinstance(v, np.generic) else v

    if not isinstance(data, dict):
        raise InputError(f"a scenario is a dict of the scenario file's tables, got {_describe(data)}", file=origin)
    try:
        data = plain(data)
        scenario = replace(_Parser(Path(origin)).scenario(data), path=None, source=data)
    except RecursionError:
        raise _too_deep(Path(origin)) from None
    resolve(scenario)  # the random field for the default seed must be placeable
    return scenario


def list_scenarios() -> list[Scenario]:
    """The shipped scenarios (scenarios/*.toml), sorted by name."""
    return sorted((load_scenario(p) for p in SCENARIO_DIR.glob("*.toml")), key=lambda s: s.name)


def resolve(scenario: Scenario, seed: int | None = None) -> Layout:
    """Resolve `scenario` for `seed` (None: the scenario's seed): random field, jittered starts, slots.

    Random obstacles come from `default_rng(SeedSequence([seed, 0]))`, start jitter from the
    independent stream `SeedSequence([seed, 1])` (uniform on the horizontal disk of radius
    `start_jitter_m`; z unchanged). The same scenario and seed always give the same layout.
    """
    seed = scenario.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}", key="seed")
    seed = int(seed)
    from swarm_mj import randomize

    scenario = randomize.apply(scenario, seed)  # this seed's map, if the file has [randomize]
    sw = scenario.swarm
    offsets = np.array(sw.formation, dtype=np.float64)
    heading = sw.heading
    start_slots = formation_slots(np.array(sw.start), offsets, heading)
    goal_slots = formation_slots(np.array(sw.goal), offsets, heading)

    obstacles = tuple(scenario.obstacles)
    if scenario.random_obstacles is not None and scenario.random_obstacles.count > 0:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0]))
        obstacles += _place_random(scenario, rng, np.vstack([start_slots, goal_slots]), seed)

    n = sw.n_uav
    starts = start_slots.copy()
    if sw.start_jitter_m > 0.0:
        rng_j = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        r = sw.start_jitter_m * np.sqrt(rng_j.uniform(size=n))
        th = rng_j.uniform(0.0, 2.0 * math.pi, size=n)
        starts[:, 0] += r * np.cos(th)
        starts[:, 1] += r * np.sin(th)
    starts.setflags(write=False)
    goal_slots.setflags(write=False)
    obstacles = order_by_kind(obstacles)  # so that field column j is obstacles[j]
    return Layout(scenario, seed, obstacles, obstacle_field(obstacles), starts, goal_slots, heading)


def obstacle_field(obstacles: tuple[ObstacleSpec, ...] | list[ObstacleSpec]) -> ObstacleField:
    """The `ObstacleField` of `obstacles` (names = the specs' names).

    ObstacleField stores columns by kind (cylinders, boxes, spheres); pass specs through
    `order_by_kind` first if column j must be obstacles[j] (`resolve` does).
    """
    ordered = order_by_kind(obstacles)
    cyl = [(o.center[0], o.center[1], o.radius, o.height) for o in ordered if isinstance(o, CylinderSpec)]
    box = [(*o.center, *o.size, math.radians(o.yaw_deg)) for o in ordered if isinstance(o, BoxSpec)]
    sph = [(*o.center, o.radius) for o in ordered if isinstance(o, SphereSpec)]
    return ObstacleField(
        np.array(cyl, dtype=np.float64).reshape(-1, 4),
        np.array(box, dtype=np.float64).reshape(-1, 7),
        np.array(sph, dtype=np.float64).reshape(-1, 4),
        tuple(o.name for o in ordered),
    )


def order_by_kind(obstacles: tuple[ObstacleSpec, ...] | list[ObstacleSpec]) -> tuple[ObstacleSpec, ...]:
    """Stable order cylinders, boxes, spheres: the column order of `ObstacleField`."""
    return tuple(o for kind in (CylinderSpec, BoxSpec, SphereSpec) for o in obstacles if isinstance(o, kind))


# ---------------------------------------------------------------------------------------------
# Locating and parsing
def _locate(ref: str | Path) -> Path:
    text = str(ref)
    looks_like_path = isinstance(ref, Path) or text.endswith(".toml") or "/" in text or "\\" in text
    if not looks_like_path:
        shipped = SCENARIO_DIR / f"{text}.toml"
        if shipped.is_file():
            return shipped
        if Path(text).is_file():
            return Path(text)
        names = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
        close = difflib.get_close_matches(text, names, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise InputError(
            f"no shipped scenario named '{text}' and no such file{hint} "
            f"(shipped: {', '.join(names) or 'none'}; or give a path to a .toml file)",
            key="scenario",
        )
    path = Path(ref)
    if not path.exists() and isinstance(ref, str) and path.name == text and (SCENARIO_DIR / text).is_file():
        return SCENARIO_DIR / text  # a shipped name given with its extension: open_field.toml
    if path.is_dir():
        raise InputError("is a directory; expected a scenario file (.toml)", file=path)
    if not path.is_file():
        raise InputError("no such scenario file (expected a path to a .toml file)", file=path)
    return path


_MISSING = object()
_TOP_KEYS = ("name", "description", "duration_s", "seed", "swarm", "obstacles", "random_obstacles", "planner",
             "environment", "sensors", "faults", "randomize", "controller", "airframe", "mismatch", "comms")
_CONTROLLER_KEYS = ("kind",)
_AIRFRAME_KEYS = ("model",)
_FAULT_KEYS = ("uav", "rotor", "t_s", "efficiency")
_ENV_KEYS = ("wind_mps", "turbulence", "turbulence_intensity")
# [sensors] key -> (SensorNoise field, factor to SI); the accepted ranges are in swarm_mj.limits
_SENSOR_KEYS = {
    "position_noise_m": ("position_m", 1.0),
    "velocity_noise_mps": ("velocity_mps", 1.0),
    "attitude_noise_deg": ("attitude_rad", math.pi / 180.0),
    "gyro_noise_dps": ("gyro_rads", math.pi / 180.0),
}
MAX_WIND_MPS = 20.0  # beyond this an X2-class quadrotor cannot hold station (tilt limit 40 deg)
_SWARM_KEYS = ("start", "goal", "formation", "parents", "start_jitter_m", "goal_tolerance_m", "cruise_speed_mps")
_SHAPE_KEYS = {
    "cylinder": ("shape", "center", "radius", "height"),
    "box": ("shape", "center", "size", "yaw_deg"),
    "sphere": ("shape", "center", "radius"),
}
_RANDOM_KEYS = ("count", "shape", "region", "radius", "height", "min_gap_m", "keep_clear_m")


def _describe(value: Any) -> str:
    """A TOML-flavoured description of a value, for messages."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"the array {value!r}" if len(repr(value)) < 60 else f"an array of {len(value)} items"
    if isinstance(value, (int, float)):
        return f"{value!r}"
    return f"{type(value).__name__} {value!r}"


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _fmt(v: tuple[float, ...] | np.ndarray) -> str:
    return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"


class _Parser:
    """Validates the parsed TOML of one file; every problem is an InputError naming file and key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str | None, message: str) -> InputError:
        return InputError(message, file=self.path, key=key)

    # -- generic readers -----------------------------------------------------------------------
    def check_keys(self, table: dict, prefix: str, allowed: tuple[str, ...], what: str) -> None:
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                if prefix and key in _TOP_KEYS:
                    hint = f"; '{key}' is a top-level key: put it above the first [table]"
                raise self.fail(
                    _join(prefix, key), f"unknown key '{key}' in {what}{hint} (valid keys: {', '.join(allowed)})"
                )

    def table(self, value: Any, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table ([{key}]), got {_describe(value)}")
        return value

    def get(self, table: dict, prefix: str, key: str, default: Any) -> Any:
        if key in table:
            return table[key]
        if default is _MISSING:
            raise self.fail(_join(prefix, key), f"required key '{key}' is missing")
        return default

    def number(self, value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"expected a number, got {_describe(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer beyond any float (TOML integers are 64-bit; tomllib reads more)
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(key, f"expected a finite number, got {value!r}")
        if positive and x <= 0.0:
            raise self.fail(key, f"must be positive (> 0), got {value!r}")
        if nonneg and x < 0.0:
            raise self.fail(key, f"must not be negative (>= 0), got {value!r}")
        self.in_range(value, key)
        return x

    def integer(self, value: Any, key: str, *, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {_describe(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be an integer >= {minimum}, got {value!r}")
        self.in_range(value, key)
        return value

    def in_range(self, value: int | float, key: str) -> None:
        """The key's physical range (swarm_mj.limits.RANGES), checked for every number read."""
        r = range_of(key)
        if r is not None and not r.contains(value):
            raise self.fail(key, f"{value!r} is out of range: expected {r.text()} ({r.why})")

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {_describe(value)}")
        return value

    def choice(self, value: Any, key: str, options: tuple[str, ...]) -> str:
        text = self.string(value, key)
        if text not in options:
            close = difflib.get_close_matches(text, options, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise self.fail(key, f"unknown value {text!r}{hint} (expected one of: {', '.join(options)})")
        return text

    def plugin_name(self, value: Any, key: str, built_in: tuple[str, ...], group: str) -> str:
        """A built-in name, an installed entry point's name or a `module:Name` reference (not imported here)."""
        text = self.string(value, key)
        if text in built_in or ":" in text:
            return text
        from swarm_mj.plugins import installed

        names = (*built_in, *installed(group))
        if text not in names:
            close = difflib.get_close_matches(text, names, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise self.fail(key, f"unknown value {text!r}{hint} (expected one of: {', '.join(names)}, "
                            "or package.module:Name)")
        return text

    def airframe_model(self, value: Any) -> str:
        """A shipped airframe's name (models/NAME.toml) or a parameter file's path (relative to this file)."""
        from swarm_mj.airframe import MODELS_DIR, shipped_airframes

        text = self.string(value, "airframe.model")
        if text in shipped_airframes():
            return text
        path = Path(text)
        if not path.is_absolute():
            path = self.path.parent / path
        if text.endswith(".toml") and path.is_file():
            return str(path.resolve())
        names = shipped_airframes()
        close = difflib.get_close_matches(text, names, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise self.fail("airframe.model", f"no shipped airframe {text!r} and no such parameter file{hint} "
                        f"(expected one of: {', '.join(names)} ({MODELS_DIR.name}/), or a path to a .toml file)")

    def vector(self, value: Any, key: str, length: int, *, positive: bool = False) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected an array of {length} numbers, got {_describe(value)}")
        if len(value) != length:
            raise self.fail(key, f"expected an array of {length} numbers, got {len(value)}: {value!r}")
        return tuple(self.number(v, f"{key}[{i}]", positive=positive) for i, v in enumerate(value))

    # -- sections --------------------------------------------------------------------------------
    def scenario(self, data: dict) -> Scenario:
        self.check_keys(data, "", _TOP_KEYS, "the top level")
        name = self.string(self.get(data, "", "name", _MISSING), "name")
        if not _NAME_RE.fullmatch(name):
            raise self.fail("name", f"{name!r} is not a valid name (expected lowercase letters, digits, '_' or '-')")
        if len(name) > MAX_NAME_CHARS:
            raise self.fail("name", f"is {len(name)} characters long (expected at most {MAX_NAME_CHARS}: it names "
                            "the run folder)")
        description = self.string(data.get("description", ""), "description")
        duration = self.number(data.get("duration_s", 60.0), "duration_s", positive=True)
        seed = self.integer(data.get("seed", 0), "seed", minimum=0)
        swarm = self.swarm(self.table(self.get(data, "", "swarm", _MISSING), "swarm"))

        raw_obs = data.get("obstacles", [])
        if not isinstance(raw_obs, list):
            raise self.fail("obstacles", f"expected an array of tables ([[obstacles]]), got {_describe(raw_obs)}")
        if len(raw_obs) > MAX_OBSTACLES:
            raise self.fail("obstacles", f"has {len(raw_obs)} obstacles (expected at most {MAX_OBSTACLES})")
        obstacles = tuple(self.obstacle(o, i) for i, o in enumerate(raw_obs))

        random_spec = None
        if "random_obstacles" in data:
            random_spec = self.random_obstacles(self.table(data["random_obstacles"], "random_obstacles"), swarm)
            if len(obstacles) + random_spec.count > MAX_OBSTACLES:
                raise self.fail("random_obstacles.count", f"{random_spec.count} random obstacles and {len(obstacles)} "
                                f"[[obstacles]] make {len(obstacles) + random_spec.count} (expected at most "
                                f"{MAX_OBSTACLES} in all: the planner checks every one each tick)")

        planner = self.table(data.get("planner", {}), "planner")
        kind = self.plugin_name(planner.get("kind", "improved"), "planner.kind", PLANNER_KINDS, "swarm_mj.planners")
        params = tuple((k, v) for k, v in planner.items() if k != "kind")
        planner_cfg = None  # a plug-in's buffers are its own
        if kind in PLANNER_KINDS:  # a plug-in's keys are its factory's to check (swarm_mj.plugins)
            try:  # checked at load, so that every command (run, export, sweep) refuses the same bad key
                planner_cfg = PlannerConfig.from_mapping(kind, dict(params), swarm.cruise_speed_mps)
            except (KeyError, TypeError, ValueError) as e:
                raise self.fail(None, str(e.args[0] if e.args else e)) from None
            for k, v in params:  # keys, types and lower bounds are the planner's to check; magnitudes are ours
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    self.in_range(v, f"planner.{k}")
        ctl = self.table(data.get("controller", {}), "controller")
        self.check_keys(ctl, "controller", _CONTROLLER_KEYS, "[controller]")
        controller = None
        if "kind" in ctl:
            controller = self.plugin_name(ctl["kind"], "controller.kind", ("cascade", "se3"), "swarm_mj.controllers")
        af = self.table(data.get("airframe", {}), "airframe")
        self.check_keys(af, "airframe", _AIRFRAME_KEYS, "[airframe]")
        airframe = self.airframe_model(af.get("model", "x2"))

        env = self.table(data.get("environment", {}), "environment")
        self.check_keys(env, "environment", _ENV_KEYS, "[environment]")
        wind = self.vector(env.get("wind_mps", [0.0, 0.0, 0.0]), "environment.wind_mps", 3)
        if math.hypot(*wind) > MAX_WIND_MPS:
            raise self.fail("environment.wind_mps", f"wind of {math.hypot(*wind):.1f} m/s is beyond the airframe's "
                            f"{MAX_WIND_MPS:g} m/s (expected a smaller [x, y, z] in m/s)")

        sensors = self.table(data.get("sensors", {}), "sensors")
        self.check_keys(sensors, "sensors", tuple(_SENSOR_KEYS), "[sensors]")
        noise = {}
        for key, (field_name, factor) in _SENSOR_KEYS.items():
            noise[field_name] = self.number(sensors.get(key, 0.0), f"sensors.{key}", nonneg=True) * factor

        raw_faults = data.get("faults", [])
        if not isinstance(raw_faults, list):
            raise self.fail("faults", f"expected an array of tables ([[faults]]), got {_describe(raw_faults)}")
        faults = tuple(sorted((self.fault(f, i, swarm.n_uav) for i, f in enumerate(raw_faults)), key=lambda f: f.t_s))

        scenario = Scenario(
            name, description, duration, seed, swarm, obstacles, random_spec, kind, params, self.path.resolve(),
            wind, SensorNoise(**noise), faults, controller=controller, airframe=airframe,
        )
        self.geometry(scenario)
        check_memory(planner_cfg, scenario)  # every buffer the input sizes, before any exists
        if "randomize" in data:
            from swarm_mj import randomize

            spec = randomize.parse(self, data["randomize"], obstacles, wind, MAX_WIND_MPS)
            scenario = dataclasses.replace(scenario, randomize=spec)
        from swarm_mj import disturbances  # [environment] turbulence, [mismatch], [comms]

        return dataclasses.replace(scenario, **disturbances.parse(self, data, env))

    def fault(self, t: Any, i: int, n: int) -> FaultSpec:
        key = f"faults[{i}]"
        t = self.table(t, key)
        self.check_keys(t, key, _FAULT_KEYS, "[[faults]]")
        uav = self.integer(self.get(t, key, "uav", _MISSING), f"{key}.uav", minimum=1)
        if uav > n:
            raise self.fail(f"{key}.uav", f"there is no UAV{uav}: the swarm has {n} (expected 1..{n})")
        rotor = self.choice(self.get(t, key, "rotor", _MISSING), f"{key}.rotor", ROTOR_NAMES)
        t_s = self.number(self.get(t, key, "t_s", _MISSING), f"{key}.t_s", nonneg=True)
        eff = self.number(self.get(t, key, "efficiency", _MISSING), f"{key}.efficiency", nonneg=True)
        return FaultSpec(uav, rotor, t_s, eff)

    def swarm(self, t: dict) -> SwarmSpec:
        self.check_keys(t, "swarm", _SWARM_KEYS, "[swarm]")
        start = self.vector(self.get(t, "swarm", "start", _MISSING), "swarm.start", 3)
        goal = self.vector(self.get(t, "swarm", "goal", _MISSING), "swarm.goal", 3)
        for key, p in (("swarm.start", start), ("swarm.goal", goal)):
            if p[2] <= 0.0:
                raise self.fail(key, f"z = {p[2]:g} m is not above the ground (expected z > 0; UAVs fly, z up)")
        if math.hypot(goal[0] - start[0], goal[1] - start[1]) < 1e-6:
            raise self.fail(
                "swarm.goal",
                f"goal {_fmt(goal)} is not horizontally away from start {_fmt(start)} (expected a different "
                "x or y: the formation heading is the horizontal direction from start to goal)",
            )

        if "formation" in t:
            raw = t["formation"]
            if not isinstance(raw, list) or not raw:
                raise self.fail("swarm.formation", f"expected a non-empty array of [x, y, z] rows, got {_describe(raw)}")
            if len(raw) > MAX_UAVS:
                raise self.fail("swarm.formation", f"has {len(raw)} rows: a swarm has at most {MAX_UAVS} UAVs")
            formation = tuple(self.vector(r, f"swarm.formation[{i}]", 3) for i, r in enumerate(raw))
            if formation[0] != (0.0, 0.0, 0.0):
                raise self.fail(
                    "swarm.formation[0]", f"the leader's row must be [0, 0, 0], got {list(raw[0])!r}"
                )
        else:
            formation = DEFAULT_FORMATION
        n = len(formation)
        for i in range(n):
            for j in range(i + 1, n):
                sep = math.dist(formation[i], formation[j])
                if sep < 2 * UAV_RADIUS_M:
                    raise self.fail(
                        f"swarm.formation[{j}]",
                        f"slots of UAV{i + 1} and UAV{j + 1} are {sep:.2f} m apart (expected at least "
                        f"{2 * UAV_RADIUS_M:g} m, two UAV radii)",
                    )

        if "parents" in t:
            parents = self.parents(t["parents"], n)
        elif formation == DEFAULT_FORMATION:
            parents = DEFAULT_PARENTS
        else:
            parents = (0,) + (1,) * (n - 1)

        jitter = self.number(t.get("start_jitter_m", 0.0), "swarm.start_jitter_m", nonneg=True)
        tol = self.number(t.get("goal_tolerance_m", 0.5), "swarm.goal_tolerance_m", positive=True)
        speed = self.number(t.get("cruise_speed_mps", 6.0), "swarm.cruise_speed_mps", positive=True)
        if jitter > 0:
            min_sep = min(
                (math.dist(formation[i], formation[j]) for i in range(n) for j in range(i + 1, n)), default=math.inf
            )
            # jittered starts must keep the safe separation (or the slots' own, if closer): a run must
            # not begin in violation of the threshold its metrics are judged by
            need = min(min_sep, SAFE_SEPARATION_M)
            if min_sep - 2 * jitter < need - 1e-9:
                raise self.fail(
                    "swarm.start_jitter_m",
                    f"{jitter:g} m is too large: two UAVs whose slots are {min_sep:.2f} m apart could start "
                    f"closer than {need:g} m (expected at most {(min_sep - need) / 2:.3f} m)",
                )
        return SwarmSpec(start, goal, formation, parents, jitter, tol, speed)

    def parents(self, raw: Any, n: int) -> tuple[int, ...]:
        key = "swarm.parents"
        if not isinstance(raw, list):
            raise self.fail(key, f"expected an array of {n} UAV numbers, got {_describe(raw)}")
        if len(raw) != n:
            raise self.fail(key, f"has {len(raw)} entries, expected {n} (one per formation row)")
        parents = tuple(self.integer(p, f"{key}[{i}]") for i, p in enumerate(raw))
        for i, p in enumerate(parents):
            if not 0 <= p <= n:
                raise self.fail(f"{key}[{i}]", f"parent {p} is not a UAV number (expected 0..{n}, 0 = none)")
        if parents[0] != 0:
            raise self.fail(f"{key}[0]", f"the leader (UAV1) must have parent 0, got {parents[0]}")
        for i, p in enumerate(parents[1:], start=1):
            if p == 0:
                raise self.fail(f"{key}[{i}]", f"UAV{i + 1} has parent 0; only the leader (UAV1) may (expected 1..{n})")
            if p == i + 1:
                raise self.fail(f"{key}[{i}]", f"UAV{i + 1} is its own parent (expected another UAV number)")
        for i in range(1, n):  # every chain must reach the leader within n steps
            seen, u = [i + 1], parents[i]
            while u != 1:
                if u in seen:
                    chain = " -> ".join(f"UAV{v}" for v in seen + [u])
                    raise self.fail(key, f"the parents form a cycle ({chain}); expected a tree rooted at UAV1")
                seen.append(u)
                u = parents[u - 1]
        return parents

    def obstacle(self, raw: Any, i: int) -> ObstacleSpec:
        prefix = f"obstacles[{i}]"
        t = self.table(raw, prefix)
        shape = self.choice(self.get(t, prefix, "shape", _MISSING), f"{prefix}.shape", tuple(_SHAPE_KEYS))
        self.check_keys(t, prefix, _SHAPE_KEYS[shape], f"a {shape} obstacle")
        name = f"obstacle_{i:02d}"
        center_len = 2 if shape == "cylinder" else 3
        center = self.vector(self.get(t, prefix, "center", _MISSING), f"{prefix}.center", center_len)
        if shape == "cylinder":
            radius = self.number(self.get(t, prefix, "radius", _MISSING), f"{prefix}.radius", positive=True)
            height = self.number(self.get(t, prefix, "height", _MISSING), f"{prefix}.height", positive=True)
            return CylinderSpec(name, center, radius, height)  # type: ignore[arg-type]
        if shape == "box":
            size = self.vector(self.get(t, prefix, "size", _MISSING), f"{prefix}.size", 3, positive=True)
            yaw = self.number(t.get("yaw_deg", 0.0), f"{prefix}.yaw_deg")
            return BoxSpec(name, center, size, yaw)  # type: ignore[arg-type]
        radius = self.number(self.get(t, prefix, "radius", _MISSING), f"{prefix}.radius", positive=True)
        return SphereSpec(name, center, radius)  # type: ignore[arg-type]

    def random_obstacles(self, t: dict, swarm: SwarmSpec) -> RandomObstaclesSpec:
        p = "random_obstacles"
        self.check_keys(t, p, _RANDOM_KEYS, "[random_obstacles]")
        count = self.integer(self.get(t, p, "count", _MISSING), f"{p}.count", minimum=0)
        shape = self.choice(self.get(t, p, "shape", _MISSING), f"{p}.shape", RANDOM_SHAPES)
        raw_region = self.get(t, p, "region", _MISSING)
        if not isinstance(raw_region, list) or len(raw_region) != 2:
            raise self.fail(f"{p}.region", f"expected [[xmin, ymin], [xmax, ymax]], got {_describe(raw_region)}")
        lo = self.vector(raw_region[0], f"{p}.region[0]", 2)
        hi = self.vector(raw_region[1], f"{p}.region[1]", 2)
        if not (lo[0] < hi[0] and lo[1] < hi[1]):
            raise self.fail(
                f"{p}.region", f"corners {list(lo)} and {list(hi)} are not ordered (expected xmin < xmax and ymin < ymax)"
            )
        radius = self.vector(self.get(t, p, "radius", _MISSING), f"{p}.radius", 2, positive=True)
        if radius[0] > radius[1]:
            raise self.fail(f"{p}.radius", f"range {list(radius)} is not ordered (expected [min, max], min <= max)")
        height = self.number(self.get(t, p, "height", _MISSING), f"{p}.height", positive=True)
        gap = self.number(t.get("min_gap_m", 2.0), f"{p}.min_gap_m", nonneg=True)
        clear = self.number(t.get("keep_clear_m", 3.0), f"{p}.keep_clear_m", nonneg=True)
        need = UAV_RADIUS_M + swarm.start_jitter_m
        if clear < need:
            raise self.fail(
                f"{p}.keep_clear_m",
                f"{clear:g} m is too small: a random obstacle could touch a UAV at its slot (expected at least "
                f"{need:g} m, the UAV radius {UAV_RADIUS_M:g} m plus swarm.start_jitter_m)",
            )
        return RandomObstaclesSpec(count, shape, (lo, hi), radius, height, gap, clear)  # type: ignore[arg-type]

    # -- geometry --------------------------------------------------------------------------------
    def geometry(self, sc: Scenario) -> None:
        """The goal beyond the tolerance; start, goal and every formation slot clear of the explicit
        obstacles, the ground and the ceiling. The rules of a file, and of each map [randomize] draws."""
        sw = sc.swarm
        distance = math.hypot(sw.goal[0] - sw.start[0], sw.goal[1] - sw.start[1])
        if sw.goal_tolerance_m >= distance:
            raise self.fail("swarm.goal_tolerance_m", f"{sw.goal_tolerance_m:g} m is not below the start-goal "
                            f"distance {distance:.2f} m (the run would count as reached before it flies)")
        offsets = np.array(sw.formation)
        field = obstacle_field(sc.obstacles)
        index = {o.name: i for i, o in enumerate(sc.obstacles)}
        for where, anchor, margin in (
            ("start", sw.start, UAV_RADIUS_M + sw.start_jitter_m),
            ("goal", sw.goal, UAV_RADIUS_M),
        ):
            slots = formation_slots(np.array(anchor), offsets, sw.heading)
            for u, slot in enumerate(slots):
                key = f"swarm.{where}" if u == 0 else f"swarm.formation[{u}]"
                who = f"swarm.{where} {_fmt(anchor)}" if u == 0 else f"UAV{u + 1}'s slot at the {where} {_fmt(slot)}"
                if slot[2] < UAV_RADIUS_M:
                    raise self.fail(
                        key, f"{who} is {slot[2]:.2f} m above the ground (expected at least {UAV_RADIUS_M:g} m)"
                    )
                if slot[2] > MAX_ALTITUDE_M - CEILING_MARGIN_M:
                    raise self.fail(
                        key, f"{who} is {slot[2]:.2f} m above the ground (expected at most "
                        f"{MAX_ALTITUDE_M - CEILING_MARGIN_M:g} m, {CEILING_MARGIN_M:g} m below the simulator's "
                        f"{MAX_ALTITUDE_M:g} m ceiling)",
                    )
            if field.count == 0:
                continue
            dist = field.surface_distance(slots)[0]
            u, j = np.unravel_index(np.argmin(dist), dist.shape)
            d = float(dist[u, j])
            if d < margin:
                obs = field.names[j]
                ref = f"{obs} (obstacles[{index[obs]}])"
                key = f"swarm.{where}" if u == 0 else f"swarm.formation[{u}]"
                who = f"swarm.{where} {_fmt(sw.start if where == 'start' else sw.goal)}" if u == 0 else (
                    f"UAV{u + 1}'s formation slot at the {where} {_fmt(slots[u])}"
                )
                state = "is inside" if d < 0 else f"is only {d:.2f} m from the surface of"
                extra = " plus swarm.start_jitter_m" if where == "start" and sw.start_jitter_m > 0 else ""
                raise self.fail(
                    key,
                    f"{who} {state} {ref} (expected at least {margin:g} m clearance, the UAV radius{extra}); "
                    f"move the {where} or the obstacle",
                )


# ---------------------------------------------------------------------------------------------
# Random field
def _footprint_radius(o: ObstacleSpec) -> float:
    """Radius of a circle in the xy plane that contains the obstacle's footprint."""
    if isinstance(o, BoxSpec):
        return math.hypot(o.size[0], o.size[1])
    return o.radius


def _most_that_fit(spec: RandomObstaclesSpec) -> int:
    """An upper bound on how many random obstacles can be placed: the densest packing of their discs.

    Each footprint contains a disc of radius rho = (least footprint radius) + min_gap_m / 2 around its
    centre, and these discs are disjoint; their centres lie in the region, so they lie in the region
    grown by rho, and no packing of equal discs in the plane is denser than pi / (2 sqrt 3).
    """
    (xmin, ymin), (xmax, ymax) = spec.region
    foot = spec.radius[0] * (math.sqrt(2.0) if spec.shape == "box" else 1.0)
    rho = foot + spec.min_gap_m / 2
    area = (xmax - xmin + 2 * rho) * (ymax - ymin + 2 * rho)
    return int(math.pi / (2 * math.sqrt(3.0)) * area / (math.pi * rho * rho)) + 1


def _place_random(
    scenario: Scenario, rng: np.random.Generator, slots: np.ndarray, seed: int
) -> tuple[ObstacleSpec, ...]:
    """Rejection-sample the random field: footprints `min_gap_m` apart, `keep_clear_m` from slots.

    Candidates are drawn in whole batches (so the draw sequence depends only on the seed), at most
    `max(_MIN_CANDIDATES, _MAX_CANDIDATES_PER_OBSTACLE * count)` of them. Gaps between obstacles
    are measured between circles containing their footprints (exact for cylinders, conservative
    for boxes and for explicit spheres); clearance from the start and goal slots is the exact
    surface distance.
    """
    spec = scenario.random_obstacles
    assert spec is not None
    (xmin, ymin), (xmax, ymax) = spec.region
    rmin, rmax = spec.radius
    fits = _most_that_fit(spec)
    if spec.count > fits:
        raise InputError(
            f"{spec.count} random obstacles cannot fit: discs of radius {rmin:g} m{' x sqrt 2 (boxes)' if spec.shape == 'box' else ''}"
            f" kept {spec.min_gap_m:g} m apart fit at most {fits} times in the region {list(spec.region[0])} .. "
            f"{list(spec.region[1])}; expected a count of at most {fits}, a larger region, or a smaller radius or min_gap_m",
            file=scenario.path,
            key="random_obstacles.count",
        )
    first = k0 = len(scenario.obstacles)
    cap = k0 + spec.count
    placed_xy = np.empty((cap, 2))
    placed_r = np.empty(cap)
    for i, o in enumerate(scenario.obstacles):
        placed_xy[i] = o.center[:2]
        placed_r[i] = _footprint_radius(o)
    k = k0
    out: list[ObstacleSpec] = []
    budget = max(_MIN_CANDIDATES, _MAX_CANDIDATES_PER_OBSTACLE * spec.count)
    tried = 0
    half_h = spec.height / 2
    while len(out) < spec.count and tried < budget:
        xy = rng.uniform((xmin, ymin), (xmax, ymax), size=(_BATCH, 2))
        if spec.shape == "cylinder":
            r = rng.uniform(rmin, rmax, size=_BATCH)
            cands = np.column_stack([xy, r, np.full(_BATCH, spec.height)])
            field = ObstacleField(cands, np.zeros((0, 7)), np.zeros((0, 4)), ("",) * _BATCH)
            foot = r
        else:
            half = rng.uniform(rmin, rmax, size=(_BATCH, 2))
            yaw = rng.uniform(0.0, math.pi, size=_BATCH)
            cands = np.column_stack([xy, np.full(_BATCH, half_h), half, np.full(_BATCH, half_h), yaw])
            field = ObstacleField(np.zeros((0, 4)), cands, np.zeros((0, 4)), ("",) * _BATCH)
            foot = np.hypot(half[:, 0], half[:, 1])
        clear_ok = field.surface_distance(slots)[0].min(axis=0) >= spec.keep_clear_m
        for i in range(_BATCH):
            if len(out) == spec.count or tried >= budget:
                break
            tried += 1
            if not clear_ok[i]:
                continue
            if k:
                d = placed_xy[:k] - xy[i]
                gaps = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) - placed_r[:k] - foot[i]
                if gaps.min() < spec.min_gap_m:
                    continue
            name = f"obstacle_{first + len(out):02d}"
            c = cands[i]
            if spec.shape == "cylinder":
                out.append(CylinderSpec(name, (float(c[0]), float(c[1])), float(c[2]), spec.height))
            else:
                out.append(
                    BoxSpec(
                        name,
                        (float(c[0]), float(c[1]), half_h),
                        (float(c[3]), float(c[4]), half_h),
                        math.degrees(float(c[6])),
                    )
                )
            placed_xy[k] = xy[i]
            placed_r[k] = foot[i]
            k += 1
    if len(out) < spec.count:
        raise InputError(
            f"could place only {len(out)} of {spec.count} random obstacles for seed {seed} in {tried} tries "
            f"(min_gap_m {spec.min_gap_m:g}, keep_clear_m {spec.keep_clear_m:g}); expected fewer obstacles, "
            "a larger random_obstacles.region, or smaller radius or gaps",
            file=scenario.path,
            key="random_obstacles.count",
        )
    return tuple(out)
