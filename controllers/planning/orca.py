"""`OrcaPlanner` (``--planner orca``): the field's standard reactive baseline, a `Planner` of the protocol.

Each UAV flies its preferred velocity toward its own goal slot, made collision-free against its
neighbours and the obstacles by ORCA (van den Berg, Guy, Lin, Manocha 2011; the kernel and its
half-planes: controllers/planning/orca_kernel.py). The choice of plane: ORCA runs in the horizontal
plane of each UAV (the 2D method of the paper, solved exactly by its incremental linear program),
and each UAV holds the height of its goal slot with a separate P law (the shipped maps are flown at
constant height among columns and walls taller than the flight; a surface below or above a UAV is
not an obstacle of its plane). No formation, no leader: every UAV is its own agent with the same
parameters, the reciprocity the method assumes.

The preferred velocity points at the UAV's next waypoint, at min(v_max, goal_gain d, sqrt(2
brake_accel d)), d the horizontal distance to the goal slot. The waypoints are each UAV's own route
from its start to its goal slot on the project's clearance grid (controllers/planning/route.py), as
the ORCA papers steer their agents by a roadmap: ORCA avoids, it does not plan, and a goal straight
behind a wall holds a purely goal-directed ORCA agent against the wall (``OrcaParams(route=False)``:
target_behind_obstacle, timeout with every UAV stopped at the wall). A waypoint is passed when the
UAV is within ``waypoint_reach`` of it. ORCA commands velocities: the setpoint is the measured
position with the new velocity as feed-forward, so the flight controller tracks the velocity.

Neighbours: the planner's own state per UAV comes from ``step``; what UAV i knows of UAV j comes
from ``self.comms`` when the simulator has a `[comms]` table (its last message), else the same
arrays. NumPy and numba only: never imports MuJoCo or the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compiled_sdf import pack
from .obstacles import ObstacleField
from .orca_kernel import orca_velocities
from ..protocols import Setpoints


@dataclass(frozen=True)
class OrcaParams:
    """ORCA's parameters (RVO2's names). Units in the comments."""

    agent_radius: float = 0.6  # m: two agents keep 1.2 m centre to centre (the paper's L_safe 1.0 m + 0.2)
    obstacle_radius: float = 0.9  # m: centre to obstacle surface (the 0.5 m safe distance + 0.4 m margin)
    tau: float = 3.0  # s, time horizon against agents
    tau_obstacle: float = 1.5  # s, time horizon against obstacles
    neighbour_dist: float = 10.0  # m, neighbours considered
    obstacle_reach: float = 8.0  # m, obstacles considered (surface distance)
    goal_gain: float = 1.0  # 1/s, preferred speed per metre from the goal slot
    brake_accel: float = 2.0  # m/s^2: preferred speed <= sqrt(2 brake_accel d)
    climb_gain: float = 1.0  # 1/s, vertical speed per metre of height error
    climb_max: float = 1.0  # m/s
    route: bool = True  # preferred velocity along each UAV's route (else straight at the goal slot)
    waypoint_reach: float = 1.5  # m: the next waypoint takes over within this distance


class OrcaPlanner:
    """ORCA for the whole swarm, one kernel call per tick (see the module docstring)."""

    name = "orca"

    def __init__(self, goal_slots: np.ndarray, field: ObstacleField, dt: float, max_speed: float,
                 params: OrcaParams = OrcaParams(), heading: float = 0.0, compiled: bool = True,
                 routes: list[np.ndarray] | None = None) -> None:
        """routes: per UAV, an (m, 3) polyline ending at its goal slot (None: straight to the goal slot)."""
        self.goal_slots = np.array(goal_slots, dtype=float).reshape(-1, 3)
        self.n = n = self.goal_slots.shape[0]
        self.params = params
        self.dt = float(dt)
        self.max_speed = float(max_speed)
        self.kind, self.par = pack(field)
        self.prm = np.array([params.agent_radius, params.obstacle_radius, params.tau, params.tau_obstacle,
                             self.dt, self.max_speed, params.neighbour_dist, params.obstacle_reach])
        self._kernel = orca_velocities if compiled else orca_velocities.py_func
        self.comms = None  # a comms board (swarm_mj's [comms]) with .pos, .vel (n, n, 3) and .ok (n, n)
        self.out = Setpoints.zeros(n)
        self.out.yaw_sp[:] = heading
        self.out.slots[:] = self.goal_slots
        self._v_pref = np.zeros((n, 2))
        self._v2 = np.zeros((n, 2))
        self._active = np.zeros(n, np.int64)
        self._nb_pos = np.zeros((n, n, 3))
        self._nb_vel = np.zeros((n, n, 3))
        self._nb_ok = ~np.eye(n, dtype=bool)
        self.routes = [np.asarray(r, float)[1:, :2] for r in routes] if routes is not None else None
        self._wp = np.zeros(n, np.int64)
        self._aim = self.goal_slots[:, :2].copy()

    def reset(self, pos: np.ndarray) -> None:
        self._wp[:] = 0
        self._aim[:] = self.goal_slots[:, :2]
        self.out.pos_sp[:] = pos
        self.out.vel_sp[:] = 0.0
        self.out.acc_sp[:] = 0.0

    def preferred(self, pos: np.ndarray) -> np.ndarray:
        """(n, 2) preferred horizontal velocities toward the goal slots."""
        p = self.params
        if self.routes is not None:
            for i, r in enumerate(self.routes):  # the next waypoint within reach: aim at the one after
                while self._wp[i] < len(r) - 1 and np.hypot(*(r[self._wp[i]] - pos[i, :2])) < p.waypoint_reach:
                    self._wp[i] += 1
                self._aim[i] = r[self._wp[i]]
        to = self._aim - pos[:, :2]
        togo = self.goal_slots[:, :2] - pos[:, :2]
        d = np.hypot(togo[:, 0], togo[:, 1])
        dn = np.hypot(to[:, 0], to[:, 1])
        speed = np.minimum(np.minimum(self.max_speed, p.goal_gain * d), np.sqrt(2.0 * p.brake_accel * d))
        np.multiply(to, (speed / np.maximum(dn, 1e-9))[:, None], out=self._v_pref)
        return self._v_pref

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        pos = np.ascontiguousarray(pos, dtype=float)
        vel = np.ascontiguousarray(vel, dtype=float)
        if self.comms is not None:
            nb_pos, nb_vel, nb_ok = self.comms.extrapolated(t), self.comms.vel, self.comms.ok  # dead-reckoned
        else:
            nb_pos, nb_vel, nb_ok = self._nb_pos, self._nb_vel, self._nb_ok
            nb_pos[:] = pos[None, :, :]
            nb_vel[:] = vel[None, :, :]
        self._kernel(pos, vel, nb_pos, nb_vel, nb_ok, self.preferred(pos), self.kind, self.par, self.prm,
                     self._v2, self._active)
        p, out = self.params, self.out
        out.vel_sp[:, :2] = self._v2
        out.vel_sp[:, 2] = np.clip(p.climb_gain * (self.goal_slots[:, 2] - pos[:, 2]), -p.climb_max, p.climb_max)
        out.pos_sp[:] = pos
        out.acc_sp[:] = 0.0
        out.formation_error[:] = 0.0
        out.vt_active[:] = False
        return out


def orca_for(layout, dt: float, compiled: bool = True, params: OrcaParams = OrcaParams()) -> OrcaPlanner:
    """The ORCA planner of a resolved scenario (swarm_mj.scenario.Layout): its goal slots, field, cruise speed."""
    sw = layout.scenario.swarm
    routes = None
    if params.route:
        from .route import plan_route

        routes = [plan_route(layout.field, s, g, compiled=compiled).waypoints
                  for s, g in zip(layout.start_positions, layout.goal_slots)]
    return OrcaPlanner(layout.goal_slots, layout.field, dt, sw.cruise_speed_mps, params, heading=layout.heading,
                       compiled=compiled, routes=routes)


__all__ = ["OrcaParams", "OrcaPlanner", "orca_for"]
