"""Planner parameters: the paper's Table 1 defaults plus every scaling to a real quadrotor.

Forces are in the paper's point-mass units ("N" in Table 1). The planner turns the APF resultant F
into a desired velocity ``v = speed_per_force * F`` (m/s), so with the default 0.01 m/s per unit and
K = 100 the goal attraction commands 1 m/s per metre of goal distance (a 1 s time constant); it is
saturated at the cruise speed (a conic attraction beyond cruise/(speed_per_force*K) = 6 m), and the
repulsion caps are expressed as multiples of that saturated attraction so that the repulsion can
always overcome it near a surface.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields
from typing import Mapping

L_SAFE_M = 1.0  # m, Table 1: minimum safe distance between UAVs (centre to centre)
OBSTACLE_SAFE_M = 0.5  # m, Table 1: minimum safe distance UAV centre to obstacle surface
KINDS = ("improved", "traditional")  # the planner kinds (scenario [planner] kind, --planner)
VARIANTS = ("engineered", "paper", "adapted")  # --variant: the paper plus every addition; the paper exactly;
# the paper with the few changes a rigid body needs (ADAPTED_VARIANT)
UAV_LAWS = ("khatib", "paper")  # inter-UAV repulsion law
VT_MODES = ("replace", "add")  # the virtual target replaces the attraction, or adds to the field
TRAP_DETECTORS = ("window", "force")  # windowed progress test, or the paper's |F_total| < trap_force
VT_LAWS = ("potential", "force")  # F_vir = phi d (gradient of 1/2 phi d^2), or the printed force 1/2 phi d^2
VT_PLACEMENTS = ("nearest", "escape")  # least-detour feasible point, or vt_distance out along the way to it
REP_CAP_MODES = ("speed", "fixed")  # obstacle-repulsion cap: rep_cap_ratio x the cruise force, or rep_cap_force

# The paper variant: the engineered defaults with every addition switched off (docs/planner.md, section 7).
PAPER_VARIANT: dict[str, object] = {
    "obstacle_margin": 0.0,
    "goal_weight_bounded": False,
    "phi_scale": 1.0,
    "uav_repulsion": "paper",
    "vt_mode": "add",
    "trap_detector": "force",
    "attraction_saturation": False,
    "goal_braking": False,
    "safety_filter": False,
    "single_file": False,
    "position_filter": False,
    "leash_reference": False,
    "route": False,
    "reform_guard": False,
    "jerk_limit": False,
    # the readings of the printed text that reproduce the paper on point masses (docs/planner.md, section 10)
    "vt_law": "force",
    "vt_placement": "escape",
    "rep_cap_mode": "fixed",
    "reference_slew": False,
    "planner_dt": 0.01,
    "accel_ff_tau": 0.0,  # the slew's raw acceleration as the feed-forward (reference.py)
    "brake_first": False,  # the slew scales every change alike (reference.py)
    "vertical_rates": False,  # no climb or descent rate on the command (vertical_rates.py)
}
# The adapted variant: the paper's reading (PAPER_VARIANT) plus the smallest declared set of changes a rigid
# quadrotor needs, no route and no single file, so that the paper's own virtual targets do the work
# (docs/planner.md, section 10: each change with its measured effect).
ADAPTED_VARIANT: dict[str, object] = PAPER_VARIANT | {
    "reference_slew": True,  # a reference the vehicle can follow (accel_max)
    "governor": True,  # the speed governed by the stopping distance to the obstacles ahead (stopping_governor.py)
    # the acceleration feed-forward low-passed (reference.py): where the governor's limit switches on and off the
    # raw slew's is a square wave at +-accel_max that drove a follower's rotors between 0 and 13 N into a column
    "accel_ff_tau": 0.1,
}
SWITCHES = ("attraction_saturation", "goal_braking", "safety_filter", "safety_guard", "single_file", "position_filter",
            "leash_reference", "virtual_targets", "goal_weight_bounded", "limit_override",
            "route", "reform_guard", "jerk_limit", "reference_slew", "governor", "brake_first", "vertical_rates")
CHOICES: dict[str, tuple[str, ...]] = {"uav_repulsion": UAV_LAWS, "vt_mode": VT_MODES,
                                       "trap_detector": TRAP_DETECTORS, "vt_law": VT_LAWS,
                                       "vt_placement": VT_PLACEMENTS, "rep_cap_mode": REP_CAP_MODES}


@dataclass(frozen=True)
class PlannerConfig:
    """All planner parameters. Units in each field's comment."""

    kind: str = "improved"  # "improved" (Ge-Cui + virtual targets + twist) or "traditional" (Khatib)
    variant: str = "engineered"  # "engineered" (the paper + every addition) or "paper" (the paper as printed)

    # --- stage switches (docs/planner.md, section 7: each is an addition to the paper) ----------
    attraction_saturation: bool = True  # attraction saturated at attraction_cap (xy) and clipped (z)
    goal_braking: bool = True  # |v_des| <= sqrt(2 brake_accel d_goal_slot)
    safety_filter: bool = True  # velocity-level safety filter (stopping limits) on v_des and v_ref
    safety_guard: bool = True  # the filter's guard: every stopping limit at once (safety_filter.py)
    single_file: bool = True  # break the V into a column on the leader's path in narrow passages
    position_filter: bool = True  # noise-gated complementary filter of the measured positions
    leash_reference: bool = True  # the reference never leads the measured position by more than leash
    virtual_targets: bool = True  # trap detector + virtual targets (improved only)
    route: bool = True  # coarse global route for the leader (route_guidance.py; improved only)
    reform_guard: bool = False  # no re-form while a follower's straight way to its V slot is blocked (off: docs/planner.md)
    jerk_limit: bool = False  # jerk-limited reference (shaping.py) instead of the slew (off: see docs/planner.md)
    uav_repulsion: str = "khatib"  # inter-UAV law: "khatib" (on l - uav_core, capped) or "paper" (cos l)
    vt_mode: str = "replace"  # "replace": (1-g) F_att + g F_vir; "add": F + g F_vir (the paper)
    trap_detector: str = "window"  # "window" (progress test) or "force" (the paper's |F| < trap_force)
    # --- readings of the printed text (docs/planner.md, section 10: each reading's measured effect) ---
    vt_law: str = "potential"  # F_vir: "potential" phi (X_v - X), or "force" 1/2 phi |X_v - X|^2 toward X_v
    vt_placement: str = "nearest"  # "nearest" (least detour) or "escape" (vt_distance out toward it)
    rep_cap_mode: str = "speed"  # improved repulsion cap: "speed" (rep_cap_ratio x cruise force) or "fixed"
    reference_slew: bool = True  # v_ref slews at accel_max (false: v_ref = v_des, the paper's point mass)
    brake_first: bool = True  # the slew gives slowing down priority over turning (reference.py)
    vertical_rates: bool = True  # the command's vertical speed within [-descent_rate, climb_rate] (vertical_rates.py)
    planner_dt: float = 0.02  # s, the planner's step (the paper's Table 1: 0.01 s); a whole number of physics steps
    governor: bool = False  # stopping-distance speed governor (stopping_governor.py; the adapted variant)
    governor_pair_hold: float = L_SAFE_M  # m, the centre distance to another UAV the governor can always stop at (Table 1)
    governor_hold: float = 0.45  # m, surface distance the governor can always stop at (< the field's own 0.57 m stall)

    # --- the paper's Table 1 -------------------------------------------------------------------
    K: float = 100.0  # attraction gain (force per m)
    eta: float = 50.0  # obstacle repulsion gain (force m^2 ... Khatib units)
    eta_uav: float = 10.0  # intra-formation (UAV-UAV) repulsion gain
    phi: float = 10.0  # virtual-target attraction gain (force per m), before `phi_scale`
    rho0: float = 5.0  # m, obstacle influence distance (on the effective distance, see margin)
    l_safe: float = L_SAFE_M  # m, UAV-UAV minimum safe centre distance (Table 1)
    obstacle_safe: float = OBSTACLE_SAFE_M  # m, UAV-obstacle minimum centre-to-surface distance (Table 1)
    trap_force: float = 0.1  # force units, Table 1's local-optimum threshold |F_total| < 0.1 (see trap_speed)

    # --- improved APF (Ge-Cui) -------------------------------------------------------------------
    m: float = 2.0  # goal-distance exponent (> 1: both repulsive terms vanish at the goal)
    goal_weight_length: float = 5.0  # m, rho_g is measured in this unit: q = (rho_g/L)^m; = rho0
    goal_weight_bounded: bool = True  # w = q/(1+q) (-> 1 far from the goal); false: w = q (Ge-Cui literal)
    rep_cap_ratio: float = 2.5  # obstacle repulsion cap, x the saturated attraction force (improved, rep_cap_mode "speed")
    rep_cap_force: float = 1500.0  # force units, the cap with rep_cap_mode "fixed" (= 2.5 x the 6 m/s cruise force)

    # --- safety margins (X2 airframe, 0.72 m tip to tip) ----------------------------------------
    obstacle_margin: float = 0.4  # m, obstacle terms act on rho - margin (singular 0.4 m from surface)
    uav_influence: float = 1.3  # m, UAV-UAV repulsion acts below this centre distance (> l_safe)
    uav_core: float = 0.7  # m, UAV-UAV repulsion acts on l - core (singular at contact ~0.72 m)
    uav_cap_ratio: float = 2.5  # UAV-UAV repulsion cap, x the saturated attraction force
    kappa: float = 0.5  # m, out-of-plane twist gain of the UAV-UAV repulsion direction (improved)
    z_min: float = 1.0  # m, reference altitude floor (the ground is not an obstacle of the field)

    # --- force -> setpoint scaling -----------------------------------------------------------
    speed_per_force: float = 0.01  # (m/s) per force unit: v_des = speed_per_force * F
    cruise_speed: float = 6.0  # m/s, the scenario's cruise_speed_mps: |v_ref| never exceeds it
    accel_max: float = 3.5  # m/s^2, |a| of the kinematic reference
    brake_accel: float = 2.0  # m/s^2, near-goal braking: v <= sqrt(2 brake_accel d_goal)
    stop_margin: float = 0.3  # m, the reference can always stop obstacle_safe + this from a surface
    pair_margin: float = 0.4  # m, the reference can always stop l_safe + this from another UAV
    reaction_time: float = 0.25  # s, the vehicle's lag behind its reference, allowed for in both stop limits
    body_radius: float = 0.36  # m, the airframe's radius (X2: 0.72 m tip to tip): the safety filter's guard
    tracking_margin: float = 0.15  # m, the controller's measured tracking error allowed for by the guard
    limit_override: bool = False  # the stop limits also cut v_ref after the slew (may exceed accel_max)
    pair_reach: float = 4.0  # m, UAV pairs nearer than this get the closing-speed limit
    leash: float = 0.5  # m, the reference never leads the measured position by more
    accel_ff_tau: float = 0.1  # s, low-pass of the acceleration feed-forward (the reference's own; 0: the slew's raw)
    track_gain: float = 1.8  # 1/s, the position loop's position gain (swarm_mj.controllers.flight.position kp) the limits assume
    position_filter_tau: float = 0.1  # s, complementary filter of the measured positions (0: raw measurements)
    position_noise_floor: float = 0.003  # m, the filter engages while the estimated position noise exceeds this

    follower_accel_ratio: float = 1.25  # followers may accelerate this x accel_max (to catch up; more costs tracking)

    # --- leader-follower (the paper's leader step-size adjustment) ------------------------------
    formation_slow_start: float = 0.5  # m, leader slows when the worst follower error exceeds this
    formation_slow_span: float = 2.0  # m, ... reaching its minimum speed this much further
    leader_min_speed_frac: float = 0.3  # fraction of cruise the leader keeps however large the error

    # --- formation break / re-form in narrow passages (both planners) ---------------------------
    break_clearance: float = 0.9  # m, a V slot (or a point ahead of it) nearer a surface breaks the V
    break_lookahead: float = 4.5  # m, how far ahead of each slot (along the flight direction) is checked
    break_hold_s: float = 1.0  # s, the V re-forms once every slot has been clear this long
    break_blend_s: float = 0.5  # s, ramp time between V and column targets
    column_trail: float = 2.0  # m, spacing along the leader's path in the column (single file)
    crumb_step: float = 0.1  # m, spacing of the recorded leader path (breadcrumbs)
    trail_lookahead: float = 2.0  # m, a follower this far behind its column slot pursues the trail instead

    # --- coarse global route and reference shaping (engineered; docs/planner.md) ---------------
    route_cell: float = 0.25  # m, grid cell of the route search
    route_inflation: float = 0.9  # m, clearance every route cell keeps (obstacle_safe + obstacle_margin)
    route_prefer: float = 3.0  # m, clearance the route keeps where there is room
    route_weight: float = 1.0  # extra cost per metre flown at route_inflation instead of route_prefer
    route_lookahead: float = 8.0  # m, the leader's carrot runs this far ahead along the route
    route_ceiling: float = 6.0  # m, the route may climb over obstacles up to this altitude (route_climb.py)
    climb_rate: float = 2.0  # m/s, the airframe's climb rate (models/<name>.toml [flight]): the route's profile, the command
    descent_rate: float = 1.5  # m/s, ... and its descent rate (a scenario's value may lower them, never raise them)
    jerk_max: float = 50.0  # m/s^3, |da/dt| of the jerk-limited reference
    jerk_settle_tau: float = 0.04  # s, time constant of its last approach to v_des (>= the planner period)

    # --- trap detector and virtual targets (improved only) ---------------------------------------
    trap_window_s: float = 1.5  # s, the window of ticks the detector looks back over
    trap_progress: float = 0.5  # m, trapped if the target distance fell less than this in the window
    trap_speed: float = 1.0  # m/s, ... and the window-mean commanded velocity is below this
    trap_min_dist: float = 1.5  # m, ... and the UAV is farther than this from its target
    phi_scale: float = 10.0  # phi * phi_scale = virtual-target gain actually used (= K by default)
    vt_step: float = 0.5  # m, lateral probing step of the placement rule
    vt_max_offset: float = 25.0  # m, farthest lateral offset probed
    vt_clearance: float = 1.2  # m, clearance (surface distance) required at and from the VT
    vt_reach: float = 1.0  # m, VT released when the UAV is this close to it
    vt_timeout_s: float = 10.0  # s, VT released after this long regardless
    vt_decay_tau: float = 0.5  # s, time constant of the released VT's exponential gain decay
    vt_distance: float = 25.0  # m, how far out the "escape" placement puts the VT

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"planner.kind must be one of {KINDS}, got {self.kind!r}")
        if self.variant not in VARIANTS:
            raise ValueError(f"planner.variant must be one of {VARIANTS}, got {self.variant!r}")
        for f in fields(self):
            if f.name in ("kind", "variant"):
                continue
            v = getattr(self, f.name)
            if f.name in SWITCHES:
                if not isinstance(v, bool):
                    raise TypeError(f"planner.{f.name} must be true or false, got {v!r}")
                continue
            if f.name in CHOICES:
                if v not in CHOICES[f.name]:
                    raise ValueError(f"planner.{f.name} must be one of {CHOICES[f.name]}, got {v!r}")
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise TypeError(f"planner.{f.name} must be a finite number, got {v!r}")
            lo, lo_incl = _RANGES.get(f.name, (0.0, False))
            if v < lo or (v == lo and not lo_incl):
                rel = ">=" if lo_incl else ">"
                raise ValueError(f"planner.{f.name} must be {rel} {lo}, got {v!r}")
        for f in fields(self):  # numbers as floats: one type per field (the compiled kernels' signatures)
            v = getattr(self, f.name)
            if isinstance(v, int) and not isinstance(v, bool):
                object.__setattr__(self, f.name, float(v))
        if self.m <= 1.0:
            raise ValueError(
                f"planner.m must be > 1 so both repulsive terms vanish at the goal, got {self.m!r}"
            )
        if self.uav_core >= self.uav_influence:
            raise ValueError("planner.uav_core must be < planner.uav_influence")
        if self.leader_min_speed_frac > 1.0:
            raise ValueError("planner.leader_min_speed_frac must be <= 1")

    # --- derived -------------------------------------------------------------------------------
    @property
    def attraction_cap(self) -> float:
        """Force at which the attraction saturates: the one that commands cruise speed."""
        return self.cruise_speed / self.speed_per_force

    @property
    def rep_cap(self) -> float:
        """Improved obstacle-repulsion cap (force units): tied to the cruise speed, or fixed."""
        return self.rep_cap_force if self.rep_cap_mode == "fixed" else self.rep_cap_ratio * self.attraction_cap

    @property
    def uav_cap(self) -> float:
        """UAV-UAV repulsion cap (force units)."""
        return self.uav_cap_ratio * self.attraction_cap

    @property
    def improved(self) -> bool:
        return self.kind == "improved"

    def switches(self) -> dict[str, object]:
        """Every stage switch and law choice, by name (metrics.json records them)."""
        return {k: getattr(self, k) for k in SWITCHES + tuple(CHOICES)} | {
            "obstacle_margin": self.obstacle_margin, "phi_scale": self.phi_scale, "kappa": self.kappa,
            "planner_dt": self.planner_dt}

    @classmethod
    def from_mapping(
        cls, kind: str, params: Mapping[str, object], cruise_speed: float, variant: str = "engineered"
    ) -> "PlannerConfig":
        """Build from a scenario's ``[planner]`` table over the `variant`'s defaults; `kind`,
        `variant` and `cruise_speed` win over params.

        Raises KeyError (unknown key, with the closest valid name), TypeError (wrong type) or
        ValueError (out of range), each naming the key. A "kind" entry in params is accepted and
        overridden by the argument; "variant" is refused (the variant is chosen per run, --variant);
        "cruise_speed" is set from the scenario's cruise_speed_mps, not from this table.
        """
        if variant not in VARIANTS:
            raise ValueError(f"planner.variant must be one of {VARIANTS}, got {variant!r}")
        names = [f.name for f in fields(cls)]
        kw: dict[str, object] = dict({"paper": PAPER_VARIANT, "adapted": ADAPTED_VARIANT}.get(variant, {}))
        for key, value in params.items():
            if key == "kind":
                continue
            if key == "variant":
                raise KeyError("planner.variant: choose the variant with --variant (or prepare(..., variant=...))")
            if key == "cruise_speed":
                raise KeyError(
                    "planner.cruise_speed: set [swarm] cruise_speed_mps instead of the planner table"
                )
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise KeyError(f"planner: unknown key {key!r}{hint}")
            if key in SWITCHES:
                if not isinstance(value, bool):
                    raise TypeError(f"planner.{key} must be true or false, got {value!r}")
                kw[key] = value
                continue
            if key in CHOICES:
                if value not in CHOICES[key]:
                    raise ValueError(f"planner.{key} must be one of {CHOICES[key]}, got {value!r}")
                kw[key] = value
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(
                    f"planner.{key} must be a number, got {type(value).__name__} {value!r}"
                )
            kw[key] = float(value)
        if isinstance(cruise_speed, bool) or not isinstance(cruise_speed, (int, float)):
            raise TypeError(f"cruise_speed_mps must be a number, got {cruise_speed!r}")
        return cls(kind=kind, variant=variant, cruise_speed=float(cruise_speed), **kw)  # type: ignore[arg-type]


# (lower bound, inclusive?) per field; fields not listed must be > 0.
_RANGES: dict[str, tuple[float, bool]] = {
    "obstacle_margin": (0.0, True),
    "kappa": (0.0, True),
    "position_filter_tau": (0.0, True),
    "accel_ff_tau": (0.0, True),
    "z_min": (-math.inf, True),
    "formation_slow_start": (0.0, True),
    "leader_min_speed_frac": (0.0, False),
    "trap_force": (0.0, True),
    "rep_cap_ratio": (1.0, False),
    "uav_cap_ratio": (1.0, False),
    "route_weight": (0.0, True),
    "governor_pair_hold": (0.0, True),
}
