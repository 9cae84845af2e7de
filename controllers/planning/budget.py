"""The memory budget of the planner's buffers that grow with its parameters, checked before they exist.

A `[planner]` value inside its documented range can still ask for a buffer that does not fit in
memory: a 1 mm `route_cell`, a trap window of days, a virtual-target probe every millimetre. Each
such buffer's size follows from the parameters alone (`planner_buffers`, one row per buffer, the
formula beside the code that allocates it); the simulator checks the rows against the budget when a
scenario loads and refuses the key that asks too much (swarm_mj/limits.py, docs/ROBUSTNESS.md).

The budget: `SWARM_MJ_MEMORY_MB` in the environment, megabytes (default 1024). The route search
also stops growing its grid at it (`route.plan_route`).

NumPy only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

MEMORY_BUDGET_ENV = "SWARM_MJ_MEMORY_MB"
DEFAULT_BUDGET_MB = 1024


def budget_bytes() -> int:
    """The memory budget in bytes (SWARM_MJ_MEMORY_MB); ValueError naming the variable if it is not a
    positive number."""
    text = os.environ.get(MEMORY_BUDGET_ENV, "").strip()
    if not text:
        return DEFAULT_BUDGET_MB * 2**20
    try:
        mb = float(text)
    except ValueError:
        mb = math.nan
    if not (math.isfinite(mb) and mb > 0):
        raise ValueError(f"{MEMORY_BUDGET_ENV}={text!r} is not a memory budget (expected megabytes > 0, "
                         f"e.g. {DEFAULT_BUDGET_MB})")
    return int(min(mb, 2.0**40) * 2**20)


@dataclass(frozen=True)
class Buffer:
    key: str  # the [planner] key that sizes it (the one a refusal names)
    what: str
    bytes: int


# -- the sizes, one body each (used by the code that allocates and by the check) ---------------------
#: The constants the sizes need, mirrored here so the check imports no numba (`swarm-mj list` loads
#: every scenario); tests/test_robust_memory.py holds each equal to its module's.
SLOW_EVERY = 5  # swarm_mj.controllers.planning.state.SLOW_EVERY: planner ticks per trap-detector tick
VT_SETBACKS = 4  # len(swarm_mj.controllers.planning.virtual_targets.SETBACKS)
VT_PATH_SAMPLES = 12  # swarm_mj.controllers.planning.virtual_targets.PATH_SAMPLES
ROUTE_PAD_M = 6.0  # swarm_mj.controllers.planning.route.RouteParams().pad

#: Peak memory of a route search per grid cell, bytes: 522-594 B measured with tracemalloc on a wall
#: with an off-line gap (0.4 and 1.5 million cells, compiled and NumPy queries), rounded up.
BYTES_PER_CELL = 640
#: Bytes the windowed trap detector holds per UAV and window tick (a distance and a 3-vector, float64).
BYTES_PER_TICK = 32
#: Bytes the virtual-target placement holds per probe point (candidates, both paths' samples, their
#: concatenation, the distances).
BYTES_PER_PROBE_POINT = 128


def corridor_margin(start, goal, pad: float) -> float:
    """The route's first corridor half-width, m: half the start-goal distance, at least `pad`."""
    return max(pad, 0.5 * math.hypot(float(goal[0]) - float(start[0]), float(goal[1]) - float(start[1])))


def grid_cells(lo, hi, cell: float) -> int:
    """Cells of the route grid over [lo, hi] (xy, m) of `cell` m (`route.clearance_grid`)."""
    return math.prod(int(math.ceil((float(h) - float(l)) / cell)) + 1 for l, h in zip(lo[:2], hi[:2]))


def corridor(start, goal, margin: float, full_lo, full_hi, cell: float) -> tuple[list[float], list[float]]:
    """A rectangle the route is searched on, (lo, hi) xy m: the start-goal box grown by `margin`, clipped
    to [full_lo, full_hi] (the obstacles' box with the start and the goal, grown by the route's pad);
    lo puts the start on a cell centre (`route.corridors`)."""
    a, b = [float(v) for v in start[:2]], [float(v) for v in goal[:2]]
    lo = [max(min(a[i], b[i]) - margin, float(full_lo[i])) for i in (0, 1)]
    hi = [min(max(a[i], b[i]) + margin, float(full_hi[i])) for i in (0, 1)]
    return [math.floor((lo[i] - a[i]) / cell) * cell + a[i] for i in (0, 1)], hi


def corridor_cells(start, goal, cell: float, pad: float = ROUTE_PAD_M, footprints=None) -> int:
    """An upper bound on the cells of the first (smallest) route grid. footprints: the xy box (lo, hi)
    holding every obstacle footprint, to which the route clips its grids (with the start and the goal,
    grown by `pad`); None: unclipped."""
    m = corridor_margin(start, goal, pad)
    if footprints is None:
        full_lo, full_hi = [-math.inf] * 2, [math.inf] * 2
    else:
        ends = [[float(start[i]), float(goal[i])] for i in (0, 1)]
        full_lo = [min(float(footprints[0][i]), *ends[i]) - pad for i in (0, 1)]
        full_hi = [max(float(footprints[1][i]), *ends[i]) + pad for i in (0, 1)]
    return grid_cells(*corridor(start, goal, m, full_lo, full_hi, cell), cell) + 4


def window_ticks(window_s: float, tick_s: float) -> int:
    """Ticks of the trap detector's window of `window_s` at one tick per `tick_s`, at least 2."""
    return max(2, int(round(window_s / tick_s)))


def lateral_offsets(max_offset: float, step: float) -> int:
    """Lateral offsets the virtual-target placement probes per side and set-back: step .. max_offset."""
    return int(max_offset / step)


def planner_buffers(cfg, n_uav: int, planner_dt: float, start, goal, obstacles: int,
                    footprints=None) -> list[Buffer]:
    """The buffers `SwarmPlanner(cfg, ...)` will allocate that its parameters size, with their bytes.

    obstacles: how many the field holds (0: no route grid, no probe queries); footprints: the xy box
    (lo, hi) of their footprints, which clips the route grid (`corridor_cells`; None: unclipped)."""
    out: list[Buffer] = []
    if not cfg.improved:
        return out
    if cfg.route and obstacles:
        cells = corridor_cells(start, goal, cfg.route_cell, footprints=footprints)
        out.append(Buffer("route_cell", f"the route grid ({cells:,} cells of {cfg.route_cell:g} m)",
                          cells * BYTES_PER_CELL))
    if cfg.virtual_targets:
        if cfg.trap_detector == "window":
            ticks = window_ticks(cfg.trap_window_s, planner_dt * SLOW_EVERY)
            out.append(Buffer("trap_window_s", f"the trap window ({ticks:,} ticks x {n_uav} UAVs)",
                              ticks * n_uav * BYTES_PER_TICK))
        if obstacles:
            pts = VT_SETBACKS * 2 * lateral_offsets(cfg.vt_max_offset, cfg.vt_step) * 2 * VT_PATH_SAMPLES
            out.append(Buffer("vt_step", f"the virtual-target probes ({pts:,} points)", pts * BYTES_PER_PROBE_POINT))
    return out


def over_budget(buffers: list[Buffer], budget: int) -> Buffer | None:
    """The largest buffer when their sum exceeds the budget, else None."""
    if sum(b.bytes for b in buffers) <= budget:
        return None
    return max(buffers, key=lambda b: b.bytes)


def size_text(nbytes: float) -> str:
    for unit, scale in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("kB", 2**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} B"
