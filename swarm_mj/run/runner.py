"""One scenario run, end to end: scenario -> layout -> world -> simulation + planner -> result -> files.

`prepare()` does every check that can fail on bad input (and raises `InputError`) before anything
is simulated or written; `fly()` runs the closed loop; the run folder is written through `rundir.staged_output`.
Scripts and tests call these directly; the command line is a thin layer over them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from swarm_mj.controllers.flight.rates import RATES, LoopRates
from swarm_mj.controllers.planning.planner import FormationSpec, SwarmPlanner
from swarm_mj.controllers.planning.planner_config import KINDS, L_SAFE_M, OBSTACLE_SAFE_M, VARIANTS, PlannerConfig
from swarm_mj.controllers.protocols import Controller, Planner
from swarm_mj import jit_notice, numba_start, plugins
from swarm_mj.loop.disturbances import at_level, prepare_disturbances
from swarm_mj.campaign.baselines import BASELINES, baseline_planner, check_safety, extra_metrics, wrap_safety
from swarm_mj.model.airframe import Airframe, airframe_named, controller_for, shipped_airframes
from swarm_mj.loop.checked import CheckedController, CheckedPlanner
from swarm_mj.errors import InputError
from swarm_mj.limits import check_memory
from swarm_mj.model.model_cache import world_model
from swarm_mj.names import Engine, values
from swarm_mj.run.metrics import RunIdentity, compute_metrics, flight_indices, time_within
from swarm_mj.loop.point import DYNAMICS, PointSimulation
from swarm_mj.run.rundir import (RUN_ARTEFACTS, check_output_dir, save_log, staged_output,  # noqa: F401
                            write_json_atomic, write_text_atomic)
from swarm_mj.scenario import MAX_DURATION_S, MIN_DURATION_S, Layout, Scenario, load_scenario, resolve
from swarm_mj.loop.goal import GoalCheck
from swarm_mj.loop.sim import RunResult, Simulation


@dataclass
class Prepared:
    scenario: Scenario
    layout: Layout
    planner_config: PlannerConfig
    airframe: Airframe
    model: mujoco.MjModel
    sim: Simulation | PointSimulation
    planner: Planner  # the built-in SwarmPlanner, or a user's object
    duration_s: float
    parents: tuple[int, ...] = ()  # the information topology flown (1-based parents, 0 the leader)
    planner_params: dict = field(default_factory=dict)  # the [planner] keys flown: the file's and the overrides
    started_utc: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))
    plugin_name: str | None = None  # the name a plug-in planner was given (`package.module:Name`, an entry point)
    airframe_model: str = "x2"  # the [airframe] model flown: a shipped name or a parameter file's path
    dynamics: str = "rigid"  # "rigid" (the MuJoCo X2) or a point model (swarm_mj.loop.point)
    safety: str = "none"  # "none" or "cbf" (swarm_mj.campaign.baselines.wrap_safety)
    disturbance: str | None = None  # a level of swarm_mj.loop.disturbances.LEVELS, or the scenario's own tables
    disturbance_record: dict = field(default_factory=dict)  # what was drawn (metrics.json "disturbances")
    controller_ref: str | None = None  # the controller's name or plug-in reference as given; None: a Python object

    @property
    def planner_kind(self) -> str:
        """The [planner] kind that flies this run again: the built-in kind or the plug-in's name."""
        return self.plugin_name or self.planner_config.kind

    @property
    def seed(self) -> int:
        return self.layout.seed

    @property
    def planner_name(self) -> str:
        if isinstance(self.planner, SwarmPlanner):
            return self.planner_config.kind
        inner = self.planner  # inside the safety filter and the comms link (swarm_mj.campaign.baselines)
        while "inner" in getattr(inner, "__dict__", {}):
            inner = inner.__dict__["inner"]
        if isinstance(inner, SwarmPlanner):
            return self.planner_config.kind + ("" if self.safety == "none" else f"+{self.safety}")
        return str(getattr(self.planner, "name", type(self.planner).__name__))

    @property
    def ident(self) -> RunIdentity:
        return RunIdentity(self.scenario.name, self.planner_name, self.seed, self.planner_config.variant)

    def use_planner(self, planner: Planner) -> None:
        """Fly `planner` (any `swarm_mj.controllers.protocols.Planner`) instead of the built-in one, held to the
        protocol at every call (swarm_mj/loop/checked.py: PlannerError naming the object and the call)."""
        self.planner = wrap_safety(CheckedPlanner(planner, self.scenario.swarm.n_uav), self)  # swarm_mj.campaign.baselines
        self.planner.reset(self.sim.pos.copy())


def prepare(scenario: str | Path | Scenario, planner: str | None = None, seed: int | None = None,
            duration_s: float | None = None, parents: tuple[int, ...] | None = None,
            planner_params: dict[str, object] | None = None, controller: str | Controller | None = None,
            variant: str | None = None, engine: str = Engine.COMPILED, dynamics: str = "rigid",
            reuse: Prepared | None = None, *, airframe: str | None = None,
            arg_names: tuple[str, str] = ("--planner", "--controller"), safety: str | None = None,
            disturbance: str | None = None) -> Prepared:
    """Load, validate and assemble a run. Raises InputError naming the file, key and problem.

    planner_params: overrides of the scenario's [planner] table (for parameter sweeps; stage
    switches such as ``safety_filter=False`` included).
    planner, controller: a built-in name, an installed plug-in's name, ``package.module:Name``
    (`swarm_mj.plugins`), or (controller) a `swarm_mj.controllers.protocols.Controller` object; None: the
    scenario's `[planner] kind` / `[controller] kind` (default cascade).
    airframe: a shipped airframe's name (x2, crazyflie2) or a parameter file; None: the scenario's
    `[airframe] model`. The controllers' gains are derived from it (`swarm_mj.controllers.flight.gains`) and the
    planner's cruise speed is capped to its `[flight] cruise_speed_max_mps`.
    arg_names: how bad planner and controller names are called in messages (sweep: --planners, --controllers).
    variant: "engineered" (the default) or "paper" (the paper's method as printed: docs/planner.md);
    the [planner] table's keys apply on top of the variant's defaults.
    engine: "compiled" (numba: the inner loop and the planner's stage kernels) or "numpy" (the NumPy
    reference of both: `swarm_mj.loop.sim.Simulation`, ``SwarmPlanner(compiled=False)``).
    dynamics: "rigid" (the MuJoCo X2, default) or "point" (the paper's first-order point masses),
    "point-accel", "point-lag" (the bridge's point models: `swarm_mj.loop.point`).
    safety: "none" (default) or "cbf": the control-barrier-function filter around the planner
    (controllers/planning/cbf_filter.py; `Prepared.use_planner` keeps it around a user's planner).
    disturbance: None (the scenario's own tables) or a level of swarm_mj.loop.disturbances.LEVELS.
    reuse: a rigid Prepared of the same scenario whose model and simulation fly this seed too when its
    world is the same (`same_world`: no model is built; the flight is the same as a fresh one's).
    """
    jit_notice.watch()  # a first run compiles the numba kernels: `fly` says so once
    numba_start.defer_blas_probe()  # numba's first load then imports no SciPy
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    _check_arguments(planner, duration_s, engine)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= 2**63 - 1):
        raise InputError(f"--seed must be a whole number from 0 to 2**63 - 1 (as a file's seed), got {seed!r}")
    if duration_s is not None and not (MIN_DURATION_S <= duration_s <= MAX_DURATION_S):
        raise InputError(f"--duration must be between {MIN_DURATION_S:g} and {MAX_DURATION_S:g} s, got {duration_s!r}")
    kind = planner or sc.planner_kind
    if dynamics not in DYNAMICS:
        raise InputError(f"--dynamics must be one of {', '.join(DYNAMICS)}, got {dynamics!r}")
    baseline = kind in BASELINES  # a planner that is not a SwarmPlanner kind (ORCA): its config is unused
    if baseline:
        kind = "improved"
    if variant is not None and variant not in VARIANTS:
        raise InputError(f"--variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    plugin_planner = kind not in plugins.BUILT_IN_PLANNERS
    if plugin_planner:  # the scenario's [planner] keys go to the plug-in's factory when it is the scenario's own
        own = planner is None or planner == sc.planner_kind
        plugin_params = (dict(sc.planner_params) if own else {}) | dict(planner_params or {})
        planner_what = arg_names[0] if planner is not None else f"{sc.path or 'scenario'}: key 'planner.kind'"
    controller = controller if controller is not None else (sc.controller or "cascade")
    controller_ref = controller if isinstance(controller, str) else None
    if isinstance(controller, str) and controller not in plugins.BUILT_IN_CONTROLLERS:
        controller = plugins.make_controller(controller, arg_names[1])
    if airframe is not None and not isinstance(airframe, str):
        raise InputError(f"--airframe must be a name or a file path, got {airframe!r}")
    model_name = airframe or sc.airframe
    if model_name not in shipped_airframes():  # a parameter file: by its absolute path, so a run folder re-flies it
        if not Path(model_name).is_file():
            raise InputError(f"--airframe {model_name!r}: no shipped airframe ({', '.join(shipped_airframes())}) "
                             "and no such parameter file")
        model_name = str(Path(model_name).resolve())
    frame = airframe_named(model_name)
    cruise = sc.swarm.cruise_speed_mps
    if frame.cruise_speed_max_mps is not None:  # the airframe's own speed (models/<name>.toml [flight])
        cruise = min(cruise, frame.cruise_speed_max_mps)
    table = {} if plugin_planner else dict(sc.planner_params) | dict(planner_params or {})
    held_rates = {"climb_rate": frame.climb_rate_mps, "descent_rate": frame.descent_rate_mps}  # the airframe's
    for key, held in held_rates.items():  # a scenario's value may lower the airframe's rate, never raise it
        if isinstance(table.get(key), (int, float)) and not isinstance(table[key], bool):
            table[key] = min(float(table[key]), held)
        elif key not in table:
            table[key] = held
    try:
        cfg = PlannerConfig.from_mapping("improved" if plugin_planner else kind, table,
                                         cruise, variant=variant or "engineered")
    except (KeyError, TypeError, ValueError) as e:
        msg = e.args[0] if e.args else str(e)
        raise InputError(str(msg), file=sc.path, key="planner") from None
    check_memory(None if plugin_planner else cfg, sc, duration_s)
    rates = planner_rates(cfg.planner_dt, sc.path)
    layout = resolve(at_level(sc, disturbance), seed)
    sc = layout.scenario  # this seed's map: [randomize] may move obstacles, start, goal, wind
    if plugin_planner:  # built (and checked) before the world: a bad plug-in fails fast
        plan = plugins.make_planner(kind, planner_what, scenario=sc, params=plugin_params)
    airframe = frame
    asked = controller  # a built-in name, or a controller object (plug-in names are objects by now)
    controller, gains = controller_for(airframe, controller)  # gains derived from the airframe
    n = sc.swarm.n_uav
    if not isinstance(asked, str):  # a user's object; the built-ins (names, or their airframe-derived objects) are ours
        controller = CheckedController(controller, n)
    reusing = (reuse is not None and dynamics == reuse.dynamics == "rigid" and reuse.sim.rates == rates
               and same_world(reuse.layout, layout) and reuse.airframe_model == model_name
               and isinstance(asked, str) and reuse.sim.controller_name == asked)
    # dm_control's MJCF (from the model cache when built before), the rotors without MuJoCo actuators: swarm_mj.loop.rotors
    model = reuse.model if reusing else world_model(layout, airframe, actuators=False)
    if reusing:
        sim = reuse.sim
    elif dynamics == "rigid":
        try:
            sim = Simulation(model, n, airframe.vehicle, gains, noise=sc.sensor_noise, seed=layout.seed,
                             controller=controller, engine=engine, rates=rates)
        except ValueError as e:
            raise InputError(f"{arg_names[1]}: {e}") from None
    else:
        if sc.faults or sc.sensor_noise.enabled or sc.turbulence or sc.mismatch:
            raise InputError(f"--dynamics {dynamics}: the scenario's rotor faults, sensor noise, turbulence and "
                             "model mismatch need the rigid "
                             "X2 (use --dynamics rigid)", file=sc.path)
        sim = PointSimulation(dynamics, n, airframe.vehicle, layout.field, model.nq, rates, float(layout.heading))
    if dynamics == "rigid":
        sim.reset(layout.start_positions, layout.heading, seed=layout.seed)  # the seed's sensor-noise stream
    else:
        sim.reset(layout.start_positions, layout.heading)
    sim.schedule_faults([(f.t_s, f.uav - 1, airframe.rotor_names.index(f.rotor), f.efficiency) for f in sc.faults])
    formation = FormationSpec(
        offsets=np.asarray(sc.swarm.formation, float),
        parents=np.asarray(parents if parents is not None else sc.swarm.parents, int),
        start=np.asarray(sc.swarm.start, float),
        goal=np.asarray(sc.swarm.goal, float),
        goal_tolerance=sc.swarm.goal_tolerance_m,
        goal_slots=layout.goal_slots,
    )
    if baseline:
        plan = baseline_planner(planner, layout, sim.rates.planner_dt, engine == Engine.COMPILED)
    elif not plugin_planner:
        try:
            plan = SwarmPlanner(cfg, formation, layout.field, sim.rates.planner_dt, compiled=engine == Engine.COMPILED)
        except ValueError as e:
            if parents is not None:
                raise InputError(f"--topology {','.join(map(str, parents))}: {e}") from None
            raise InputError(str(e), file=sc.path, key="swarm.parents") from None
    plan.reset(sim.pos.copy())
    duration_s = duration_s or sc.duration_s
    if dynamics == "rigid":  # the flight that `sim.reset` + `sim.step` fly
        sim.configure(duration_s, reached=goal_check(layout.goal_slots, sc.swarm.goal_tolerance_m))
    flown_params = plugin_params if plugin_planner else dict(sc.planner_params) | dict(planner_params or {})
    prep = Prepared(sc, layout, cfg, airframe, model, sim, plan, duration_s, tuple(int(v) for v in formation.parents),
                    flown_params, plugin_name=kind if plugin_planner else None, airframe_model=model_name,
                    dynamics=dynamics, safety=check_safety(safety), disturbance=disturbance,
                    controller_ref=controller_ref)
    if dynamics == "rigid":
        prep.disturbance_record = prepare_disturbances(prep)  # turbulence, mismatch
    wrapped = wrap_safety(plan, prep)  # the CBF filter, the [comms] link (swarm_mj.campaign.baselines)
    if wrapped is not plan:
        prep.planner = wrapped
        wrapped.reset(sim.pos.copy())
    return prep


def planner_rates(planner_dt: float, path=None) -> LoopRates:
    """The loop rates with the planner ticking every `planner_dt` s: a whole number of physics steps
    that divides the physics rate (the rigid loop decimates one step; the point loop steps the same)."""
    hz = RATES.physics_hz
    steps = planner_dt * hz
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1 or hz % round(steps):
        ok = ", ".join(f"{k / hz:g}" for k in range(1, hz // 10 + 1) if hz % k == 0)
        raise InputError(f"planner.planner_dt = {planner_dt:g} s is not a whole number of {1 / hz:g} s physics steps "
                         f"dividing {hz} Hz; use one of {ok}", file=path, key="planner.planner_dt")
    return LoopRates(planner_hz=hz // round(steps))


def same_world(a: Layout, b: Layout) -> bool:
    """Two layouts fly in the same model and simulation: the same obstacles, goal, wind, sensors and
    swarm size (the UAVs' start positions and heading are state, set by `Simulation.reset`); never with
    [mismatch] or turbulence, whose draws change the model and the simulation per seed."""
    sa, sb = a.scenario, b.scenario
    return (a.obstacles == b.obstacles and sa.swarm.goal == sb.swarm.goal and sa.wind_mps == sb.wind_mps
            and sa.sensor_noise == sb.sensor_noise and sa.swarm.n_uav == sb.swarm.n_uav
            and not (sa.mismatch or sb.mismatch or sa.turbulence or sb.turbulence))  # per-seed model draws


def _check_arguments(planner, duration_s, engine) -> None:
    """The arguments' types and names, each blamed on the argument (not on the scenario file)."""
    if planner is not None and not isinstance(planner, str):  # names (built-in or plug-in) are swarm_mj.plugins'
        raise InputError(f"planner {planner!r}: a name ({', '.join(KINDS)} or package.module:Name); fly your own "
                         "planner object with swarm_mj.fly(..., planner=obj)", key="planner")
    if duration_s is not None and (isinstance(duration_s, bool) or not isinstance(duration_s, (int, float))):
        raise InputError(f"--duration must be a number of seconds, got {duration_s!r}", key="duration_s")
    if engine not in values(Engine):
        raise InputError(f"engine must be 'compiled' or 'numpy', got {engine!r}", key="engine")


def goal_check(goal_slots: np.ndarray, tolerance: float) -> GoalCheck:
    """The contract's "reached" (`swarm_mj.loop.goal`): the leader within `tolerance` of the goal and
    every follower within it of its slot at the goal."""
    return GoalCheck(goal_slots, tolerance)


def fly(p: Prepared, progress: Callable[[float], None] | None = None, stop_on_contact: bool = True) -> RunResult:
    """Run the closed loop until the goal, a contact, divergence or the time limit: `Simulation.run`
    with the engine chosen at `prepare`, or the point-mass loop of `swarm_mj.loop.point` (`dynamics`)."""
    reached = goal_check(p.layout.goal_slots, p.scenario.swarm.goal_tolerance_m)
    try:
        return p.sim.run(p.planner, p.duration_s, reached=reached, progress=progress, stop_on_contact=stop_on_contact)
    finally:
        jit_notice.report()


def metrics_of(p: Prepared, r: RunResult) -> dict:
    # the leader's actual (jittered) start, and its goal
    start, goal = p.layout.start_positions[0], np.asarray(p.scenario.swarm.goal, float)
    return compute_metrics(p.ident, r.status, r.time_to_goal_s, r.contacts, r.log, p.layout.field,
                           start, goal, r.sim_time_s, r.wall_time_s) | {
        "controller": p.sim.controller_name,
        "compile_s": round(r.compile_s, 3),  # numba compiling during the flight, not in wall_time_s
        "airframe": p.airframe.name,
        "dynamics": p.dynamics,
        # the centre nearer a surface than the X2's rotor tips: a real airframe would have touched it
        "time_within_rotor_radius_s": time_within(r.log, p.layout.field, p.airframe.radius),
        "rotor_radius_m": round(p.airframe.radius, 4),
        "end_reason": r.reason,
        "virtual_target_events": len(getattr(p.planner, "vt_events", [])),
        "planner_switches": p.planner_config.switches() if p.planner_name.split("+")[0] in KINDS else None,
    } | extra_metrics(p) | flight_indices(r.log, p.layout.field, L_SAFE_M, OBSTACLE_SAFE_M, p.airframe.disk_radius, p.sim.rates.planner_dt)


def default_out_dir(prep: Prepared) -> Path:
    """runs/<scenario>-<planner>-<each non-default choice>-seed<N> (swarm_mj.run.choices)."""
    from swarm_mj.run.choices import default_out_dir as named

    return named(prep)
