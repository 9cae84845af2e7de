"""Run logs: preallocated arrays filled by the simulation loop at the log rate.

Every array is indexed by sample first. Shapes use T for the number of samples written so far
(`RunLog.count`) and n for the number of UAVs. Units are SI; quaternions are MuJoCo's wxyz.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ContactEvent:
    """One contact that involves a UAV geom. A contact that persists is recorded once, when it starts."""

    t: float  # s
    a: str  # geom name, e.g. "uav3/rotor_fl"
    b: str  # the other geom, e.g. "obstacle_04" or "ground"

    def to_json(self) -> dict[str, float | str]:
        return {"t": round(self.t, 4), "a": self.a, "b": self.b}


SETPOINT_COLUMNS = ("vel_sp", "yaw_sp", "slots", "virtual_target", "vt_active", "formation_error")


@dataclass
class RunLog:
    """Time series of one run, sampled every `dt` seconds (the log rate).

    Arrays are allocated once for the whole run (`capacity` samples) and filled in place; use the
    views returned by `trimmed()` (or slice with `count`) to read what was written.
    """

    n_uav: int
    nq: int
    dt: float  # s between samples
    capacity: int
    t: np.ndarray = field(init=False)  # (T,) s
    qpos: np.ndarray = field(init=False)  # (T, nq) MuJoCo qpos (for replay rendering)
    pos: np.ndarray = field(init=False)  # (T, n, 3) m, UAV body origin (= centre of mass), world
    vel: np.ndarray = field(init=False)  # (T, n, 3) m/s, world
    quat: np.ndarray = field(init=False)  # (T, n, 4) wxyz, body to world
    omega: np.ndarray = field(init=False)  # (T, n, 3) rad/s, body frame
    pos_sp: np.ndarray = field(init=False)  # (T, n, 3) m, the planner's position setpoint
    vel_sp: np.ndarray = field(init=False)  # (T, n, 3) m/s, the planner's velocity setpoint
    yaw_sp: np.ndarray = field(init=False)  # (T, n) rad
    slots: np.ndarray = field(init=False)  # (T, n, 3) m, each UAV's formation slot (world)
    virtual_target: np.ndarray = field(init=False)  # (T, n, 3) m, active virtual target points
    vt_active: np.ndarray = field(init=False)  # (T, n) bool
    formation_error: np.ndarray = field(init=False)  # (T, n) m, distance to the slot
    rotor_cmd: np.ndarray = field(init=False)  # (T, n, 4) N, commanded rotor thrusts
    rotor_thrust: np.ndarray = field(init=False)  # (T, n, 4) N, actual (lagged) rotor thrusts
    count: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        c, n = self.capacity, self.n_uav
        self.t = np.zeros(c)
        self.qpos = np.zeros((c, self.nq))
        self.pos = np.zeros((c, n, 3))
        self.vel = np.zeros((c, n, 3))
        self.quat = np.zeros((c, n, 4))
        self.omega = np.zeros((c, n, 3))
        self.pos_sp = np.zeros((c, n, 3))
        self.vel_sp = np.zeros((c, n, 3))
        self.yaw_sp = np.zeros((c, n))
        self.slots = np.zeros((c, n, 3))
        self.virtual_target = np.zeros((c, n, 3))
        self.vt_active = np.zeros((c, n), dtype=bool)
        self.formation_error = np.zeros((c, n))
        self.rotor_cmd = np.zeros((c, n, 4))
        self.rotor_thrust = np.zeros((c, n, 4))

    @property
    def samples(self) -> int:
        """The samples to read: `count`, or every row of a log whose arrays were set whole (count 0)."""
        return int(self.count) if self.count > 0 else len(self.t)

    @property
    def full(self) -> bool:
        return self.count >= self.capacity

    def record(self, t: float, qpos, pos, vel, quat, omega, rotor_cmd, rotor_thrust, pos_sp) -> None:
        """One row of the state columns (and the tracked position setpoint); nothing when full.
        The compiled inner loop (`swarm_mj.loop.engine.run_steps`) writes the same columns in numba."""
        i = self.count
        if i >= self.capacity:
            return
        self.t[i] = t
        self.qpos[i] = qpos
        self.pos[i] = pos
        self.vel[i] = vel
        self.quat[i] = quat
        self.omega[i] = omega
        self.rotor_cmd[i] = rotor_cmd
        self.rotor_thrust[i] = rotor_thrust
        self.pos_sp[i] = pos_sp
        self.count = i + 1

    def fill_setpoints(self, c0: int, c1: int, sp) -> None:
        """Rows c0..c1-1 get the planner's setpoint columns of `sp` (constant over a planner period);
        an overlay field the planner leaves None is left as it is."""
        if c1 <= c0:
            return
        for name in SETPOINT_COLUMNS:
            v = getattr(sp, name, None)
            if v is not None:
                getattr(self, name)[c0:c1] = v

    def trimmed(self) -> "RunLog":
        """A shallow copy whose arrays are views of the first `count` samples."""
        out = RunLog.__new__(RunLog)
        out.__dict__.update(self.__dict__)
        for k, v in self.__dict__.items():
            if isinstance(v, np.ndarray):
                out.__dict__[k] = v[: self.count]
        out.capacity = self.count
        return out
