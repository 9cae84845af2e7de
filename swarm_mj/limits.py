"""The physical range of every numeric scenario key, in one table, and the simulator's hard bounds.

The scenario's readers (`swarm_mj.scenario.readers.Reader.in_range`) check every number read against
`RANGES`, so a value outside its range is refused on load with the key, the value and the range;
nothing downstream (the planner, the random placement, the plots) ever sees 1e300. The rows of an
obstacle's own keys (`obstacles[].radius`, ...) come from the shapes' modules (swarm_mj.shapes).
docs/ROBUSTNESS.md prints this table (`ranges_markdown()`; a test keeps the two equal).

Keys are the dotted keys of the messages with array indices written `[]`; a vector component may
have its own entry (`swarm.start[2]` is the altitude), else the vector's `[]` entry applies.
"""

from __future__ import annotations

import math
import re

from swarm_mj.errors import InputError
from swarm_mj.ranges import Range
from swarm_mj.shapes import obstacle_ranges

#: The simulator's ceiling: a UAV above it has diverged (sim.py ends the run).
MAX_ALTITUDE_M = 200.0
#: Start and goal slots must stay this far below the ceiling (an overshoot must not end the run).
CEILING_MARGIN_M = 10.0
#: Horizontal half-size of the world: positions, obstacle centres and the random region lie within it.
WORLD_HALF_M = 1000.0
#: The largest swarm: the planner's pairwise terms grow as N^2 and the model compiles N quadrotors.
MAX_UAVS = 256
#: The most obstacles (explicit plus random) a world holds: the planner checks every one each tick.
MAX_OBSTACLES = 1000
#: The longest scenario name: it names the run folder (and its staging folder beside it).
MAX_NAME_CHARS = 100
#: The simulator's speed bound: a UAV faster than this has diverged (sim.py ends the run).
MAX_SPEED_MPS = 40.0
#: The most a [planner] number may be in magnitude (the planner checks its own lower bounds).
PLANNER_VALUE_MAX = 1.0e6
#: The steadiest wind (magnitude) a scenario may ask: beyond it an X2-class quadrotor cannot hold
#: station (tilt limit 40 deg; open_field: reached in a 12 m/s crosswind, fails at 15).
MAX_WIND_MPS = 20.0
#: The video's frame size in pixels: at least 16 a side, at most 4K UHD (3840 x 2160), as
#: `swarm-mj run --size` and `Run.write(size=...)` check it before the flight; the MP4 encoder
#: also needs even sides (swarm_mj.video.annotate.check_video_size).
VIDEO_MIN_PX = 16
VIDEO_MAX_WIDTH_PX = 3840
VIDEO_MAX_HEIGHT_PX = 2160
#: The video's frame rate, frames per second (--fps, Run.write(fps=...)).
VIDEO_FPS_MIN = 1
VIDEO_FPS_MAX = 240


def video_size_ok(w: int, h: int) -> bool:
    """A frame size inside the video limits (the sides' parity is the encoder's check)."""
    return VIDEO_MIN_PX <= w <= VIDEO_MAX_WIDTH_PX and VIDEO_MIN_PX <= h <= VIDEO_MAX_HEIGHT_PX


def video_size_text() -> str:
    """The video limits as the messages give them: width 16..3840 and height 16..2160 pixels."""
    return (f"width {VIDEO_MIN_PX}..{VIDEO_MAX_WIDTH_PX} and height {VIDEO_MIN_PX}..{VIDEO_MAX_HEIGHT_PX} pixels")


_Z_TOP = MAX_ALTITUDE_M - CEILING_MARGIN_M
_XY = Range(-WORLD_HALF_M, WORLD_HALF_M, "m", "inside the world")
_ALT = Range(0.0, _Z_TOP, "m", f"above the ground, {CEILING_MARGIN_M:g} m below the {MAX_ALTITUDE_M:g} m ceiling",
             lo_open=True)

RANGES: dict[str, Range] = {
    "duration_s": Range(0.1, 3600.0, "s", "a few planner ticks to an hour (the log is allocated up front)"),
    "seed": Range(0, 2**63 - 1, "", "a TOML integer"),
    "swarm.start[]": _XY,
    "swarm.start[2]": _ALT,
    "swarm.goal[]": _XY,
    "swarm.goal[2]": _ALT,
    "swarm.formation[][]": Range(-50.0, 50.0, "m", "a formation offset: a swarm within 100 m"),
    "swarm.parents[]": Range(0, MAX_UAVS, "", "a UAV number, 0 for the leader (also <= the swarm's size)"),
    "swarm.start_jitter_m": Range(0.0, 10.0, "m", "a scatter of the starts, not a new start"),
    "swarm.goal_tolerance_m": Range(0.0, 5.0, "m",
                                    "'reached' means at the goal (also below the start-goal distance)", lo_open=True),
    "swarm.cruise_speed_mps": Range(0.0, 20.0, "m/s",
                                    f"an X2-class quadrotor's (the simulator stops at {MAX_SPEED_MPS:g} m/s)",
                                    lo_open=True),
    "obstacles[].center[]": Range(-WORLD_HALF_M, WORLD_HALF_M, "m", "inside the world"),
    **obstacle_ranges(),  # each shape's own keys (swarm_mj.shapes)
    "random_obstacles.count": Range(0, MAX_OBSTACLES, "", "obstacles the planner checks every tick"),
    "random_obstacles.region[][]": _XY,
    "random_obstacles.radius[]": Range(0.0, 100.0, "m", "footprint radius (boxes: half-extent)", lo_open=True),
    "random_obstacles.height": Range(0.0, 1000.0, "m", "obstacle height", lo_open=True),
    "random_obstacles.min_gap_m": Range(0.0, 100.0, "m", "gap between footprints"),
    "random_obstacles.keep_clear_m": Range(0.0, 100.0, "m", "clearance around the start and goal slots"),
    "environment.wind_mps[]": Range(-MAX_WIND_MPS, MAX_WIND_MPS, "m/s",
                                    f"a gale; also a magnitude <= {MAX_WIND_MPS:g} (open_field: reached in 12 m/s "
                                    "crosswind, fails at 15)"),
    "sensors.position_noise_m": Range(0.0, 1.0, "m", "noise a flight controller can use"),
    "sensors.velocity_noise_mps": Range(0.0, 2.0, "m/s", "noise a flight controller can use"),
    "sensors.attitude_noise_deg": Range(0.0, 10.0, "deg", "noise a flight controller can use"),
    "sensors.gyro_noise_dps": Range(0.0, 30.0, "deg/s", "noise a flight controller can use"),
    "faults[].uav": Range(1, MAX_UAVS, "", "a UAV number (also <= the swarm's size)"),
    "faults[].t_s": Range(0.0, 3600.0, "s", "within the longest run"),
    "faults[].efficiency": Range(0.0, 1.0, "", "0 rotor lost .. 1 healthy"),
    "randomize.nominal_seed": Range(0, 2**63 - 1, "", "a TOML integer"),
    "randomize.start_shift_m": Range(0.0, 10.0, "m", "a scatter of the start, not a new start"),
    "randomize.goal_shift_m": Range(0.0, 10.0, "m", "a scatter of the goal, not a new goal"),
    "randomize.wind_mps[][]": Range(-MAX_WIND_MPS, MAX_WIND_MPS, "m/s", "as environment.wind_mps"),
    "randomize.obstacles[].index": Range(0, MAX_OBSTACLES, "", "an [[obstacles]] entry"),
    "randomize.obstacles[].shift[][]": Range(-100.0, 100.0, "m", "a move of the obstacle, not a new map"),
    "randomize.obstacles[].size[][]": Range(0.0, 500.0, "m", "as obstacles[].size", lo_open=True),
    "randomize.obstacles[].radius[]": Range(0.0, 500.0, "m", "as obstacles[].radius", lo_open=True),
    "randomize.obstacles[].height[]": Range(0.0, 1000.0, "m", "as obstacles[].height", lo_open=True),
    "randomize.obstacles[].yaw_deg[]": Range(-360.0, 360.0, "deg", "as obstacles[].yaw_deg"),
    "planner.z_min": Range(-PLANNER_VALUE_MAX, _Z_TOP, "m", "the reference's altitude floor: below the ceiling "
                           f"less its {CEILING_MARGIN_M:g} m margin, as every altitude"),
    "planner.route_ceiling": Range(-PLANNER_VALUE_MAX, _Z_TOP, "m", "the highest the route may climb over "
                                   f"obstacles: below the ceiling less its {CEILING_MARGIN_M:g} m margin, as every altitude"),
    "planner.*": Range(-PLANNER_VALUE_MAX, PLANNER_VALUE_MAX, "",
                       "a finite planner parameter (the planner checks its own lower bounds)"),
}

_INDEX = re.compile(r"\[\d+\]")


def range_of(key: str) -> Range | None:
    """The range of a dotted key such as `obstacles[3].center[1]` (None: a key without a range)."""
    generic = _INDEX.sub("[]", key)
    last = re.search(r"\[\d+\]$", key)
    if last:  # a vector component may have its own entry: swarm.start[2]
        specific = _INDEX.sub("[]", key[: last.start()]) + last.group()
        if specific in RANGES:
            return RANGES[specific]
    if generic in RANGES:
        return RANGES[generic]
    if key.startswith("planner."):
        return RANGES["planner.*"]
    return None


def ranges_markdown() -> str:
    """The table of RANGES as Markdown (what docs/ROBUSTNESS.md shows)."""
    rows = ["| key | accepted | why |", "|---|---|---|"]
    for key, r in RANGES.items():
        rows.append(f"| `{key}` | {r.text()} | {r.why} |")
    return "\n".join(rows)


# ---------------------------------------------------------------------------------------------
# The memory budget: every buffer sized from input, checked before it is allocated
#: How each budgeted key scales its buffer (bytes ~ value ** exponent): what a refusal suggests.
_BUDGET_EXPONENT = {"route_cell": -2.0, "trap_window_s": 1.0, "vt_step": -1.0, "duration_s": 1.0}


def memory_budget() -> int:
    """The memory budget in bytes: SWARM_MJ_MEMORY_MB (default 1024 MB); InputError if it is not a number > 0."""
    from swarm_mj.controllers.planning.budget import budget_bytes

    try:
        return budget_bytes()
    except ValueError as e:
        raise InputError(str(e)) from None


def log_bytes(n_uav: int, duration_s: float) -> int:
    """Bytes of the run log `Simulation.run` allocates up front for `duration_s` (swarm_mj.loop.log.RunLog)."""
    from swarm_mj.controllers.flight.rates import RATES
    from swarm_mj.loop.log import RunLog

    one = RunLog(n_uav=n_uav, nq=7 * n_uav, dt=RATES.log_dt, capacity=1)
    per_sample = sum(v.nbytes for v in vars(one).values() if hasattr(v, "nbytes"))
    return int((duration_s * RATES.log_hz + 2) * per_sample)


def footprint_box(scenario) -> tuple[list[float], list[float]] | None:
    """The xy box (lo, hi) m holding every obstacle footprint of the scenario as its file places them: its
    obstacles and its random region grown by the largest random footprint (None without obstacles).
    `[randomize]` shifts (metres) may move a few beyond it; the route search caps its grid at the budget
    regardless (`route.corridors`)."""
    from swarm_mj.shapes import SHAPES, shape_of

    lo, hi = [math.inf, math.inf], [-math.inf, -math.inf]

    def add(x: float, y: float, r: float) -> None:
        lo[:] = [min(lo[0], x - r), min(lo[1], y - r)]
        hi[:] = [max(hi[0], x + r), max(hi[1], y + r)]

    for o in scenario.obstacles:
        m = shape_of(o)
        row = m.field_row(o)
        add(row[0], row[1], m.footprint_radius(o))
    ro = scenario.random_obstacles
    if ro is not None and ro.count:
        r = SHAPES[ro.shape].footprint_at(ro.radius[1])  # at the top of the drawn range: the largest
        for x, y in ro.region:
            add(x, y, r)
    return None if lo[0] > hi[0] else (lo, hi)


def check_memory(cfg, scenario, duration_s: float | None = None) -> None:
    """Refuse (InputError naming the key) a scenario whose input-sized buffers exceed the memory budget:
    the run log, the route grid, the trap window and the virtual-target probes (their sizes:
    controllers/planning/budget.py). `cfg` is the PlannerConfig the run will fly (None: a plug-in planner,
    whose buffers are its own)."""
    from swarm_mj.controllers.flight.rates import RATES
    from swarm_mj.controllers.planning.budget import MEMORY_BUDGET_ENV, Buffer, over_budget, planner_buffers, size_text

    sw = scenario.swarm
    duration = scenario.duration_s if duration_s is None else duration_s
    count = len(scenario.obstacles) + (scenario.random_obstacles.count if scenario.random_obstacles else 0)
    rows = [] if cfg is None else planner_buffers(cfg, sw.n_uav, getattr(cfg, "planner_dt", RATES.planner_dt),
                                                  sw.start, sw.goal, count, footprint_box(scenario))
    rows.append(Buffer("duration_s", f"the run log ({duration:g} s of {sw.n_uav} UAVs at {RATES.log_hz} Hz)",
                       log_bytes(sw.n_uav, duration)))
    budget = memory_budget()
    worst = over_budget(rows, budget)
    if worst is None:
        return
    key = worst.key if worst.key == "duration_s" else f"planner.{worst.key}"
    value = duration if worst.key == "duration_s" else getattr(cfg, worst.key)
    avail = budget - (sum(b.bytes for b in rows) - worst.bytes)
    hint = ""
    if avail > 0:
        e = _BUDGET_EXPONENT[worst.key]
        fit = value * (avail / worst.bytes) ** (1.0 / e)
        hint = f"expected {key.split('.')[-1]} {'<=' if e > 0 else '>='} {fit:.3g}, or "
    if worst.key == "vt_step":  # the probes are vt_max_offset / vt_step per side: name both
        hint += f"vt_max_offset <= {cfg.vt_max_offset * avail / worst.bytes:.3g}, or " if avail > 0 else ""
        value = f"{value:g} (with vt_max_offset = {cfg.vt_max_offset:g})"
    else:
        value = f"{value:g}"
    raise InputError(
        f"{value} asks for {worst.what}: {size_text(worst.bytes)}, beyond the memory budget of "
        f"{size_text(budget)} ({hint}a larger budget: {MEMORY_BUDGET_ENV}=MEGABYTES)",
        file=scenario.path, key=key)
