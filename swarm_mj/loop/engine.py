"""The compiled inner steps: every physics step between two planner ticks in one numba call.

`CompiledSteps` is the default engine of `swarm_mj.loop.inner_steps` (the seam between the loop's policy,
`swarm_mj.loop.sim.Simulation.step`, and its engine): `run_steps` runs, for each physics step k of one
planner period, what `InterpretedSteps` does in Python: the controller's compiled fused tick (the
built-in cascade: `swarm_mj.controllers.flight.cascade.cascade_tick`, on the controller's own arrays), the
100 Hz log row and divergence test, the rotor wrenches and motor lag (`_rotor_step`, the formulas of
`swarm_mj.loop.rotors`, on the simulation's arrays) and MuJoCo's `mj_step`, called through its C library
from inside the compiled function with MjModel/MjData's own addresses (no copy, no Python per
step). Contacts are caught at every step: the kernel reads `mjData.ncon` after each step and returns
to the policy when it is non-zero, which classifies them and resumes the kernel. The policy keeps
what needs Python: the planner, faults, the goal check, contacts, the setpoint columns of the log,
progress callbacks and the reasons written into the result.

`run_ticks` goes one step further when the planner offers its fused tick (the built-in planner with
built-in stages: `swarm_mj.controllers.planning.planner_tick`): after a flight's first tick, whole planner
periods, each opened by the planner's compiled tick and flown by `run_steps`, run in one call for as
long as the policy has nothing to do; it returns at a planner event (Python's part of the tick), a
contact, divergence, a motor fault due, the goal (`swarm_mj.loop.goal.within_goal`, the one body of
the test), a progress report or the time limit, and the policy acts as it does after any tick
(`Simulation._coast`). Writing the setpoint columns of the log rows is the one policy step it does
itself (`_fill_setpoints`, what `RunLog.fill_setpoints` does in Python).

What it cannot fly runs in the interpreted steps (`Simulation.engine` says which one runs and why):
a controller without a compiled fused tick, and sensor noise (the estimator's NumPy random stream).

The `mjData` fields the kernel reads (`ncon`, `time`, warning counters) are found once per process
from the binding's own array views and verified on a probe model with a known contact; if anything
does not check out, the compiled engine is reported unavailable and the interpreted steps run.
"""

from __future__ import annotations

import ctypes
import glob
import os
from functools import lru_cache

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from swarm_mj.controllers.flight.cascade import S_TARGET, cascade_tick
from swarm_mj.loop.health import INSTABILITY
from swarm_mj.controllers.planning.planner_tick import planner_tick
from swarm_mj.loop.goal import within_goal
from swarm_mj.loop.inner_steps import CONTACT, DIVERGED, DONE, EVENT, TAIL
from swarm_mj.limits import MAX_ALTITUDE_M, MAX_SPEED_MPS


@intrinsic
def _mj_step(typingctx, fn, m, d):
    """Call the C function at address `fn` as void f(const mjModel*, mjData*)."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        f, mm, dd = args
        voidp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [voidp, voidp])
        builder.call(builder.inttoptr(f, fnty.as_pointer()), [builder.inttoptr(mm, voidp), builder.inttoptr(dd, voidp)])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def _bad_state(qpos, qvel, vel, pos, warn, warn_idx, max_speed, max_alt):
    """`swarm_mj.loop.health.diverged_reason`'s test (True/False only; Python writes the reason)."""
    for x in qpos:
        if not np.isfinite(x):
            return True
    for x in qvel:
        if not np.isfinite(x):
            return True
    for i in range(vel.shape[0]):
        if np.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2]) > max_speed:
            return True
        if pos[i, 2] > max_alt:
            return True
    for w in warn_idx:
        if warn[w] > 0:
            return True
    return False


@njit(cache=True, inline="always")
def _rotor_step(q2, ctrl, act, eff, body, arm, yaw, tau, fmax, xfrc, dt):
    """swarm_mj.loop.rotors.RotorLoop.step: every UAV's rotor wrench into xfrc_applied from the motor state
    and the qpos attitude, then the motor state advanced one step (MuJoCo's filter, Euler)."""
    for u in range(q2.shape[0]):
        w, x, y, z = q2[u, 3], q2[u, 4], q2[u, 5], q2[u, 6]
        nrm = np.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / nrm, x / nrm, y / nrm, z / nrm
        f = 0.0
        mx = 0.0
        my = 0.0
        mz = 0.0
        for c in range(4):
            j = 4 * u + c
            t = eff[j] * act[j]
            f += t
            mx += t * arm[u, c, 0]
            my += t * arm[u, c, 1]
            mz += t * yaw[u, c]
        ww, xx, yy, zz = w * w, x * x, y * y, z * z
        r00, r01, r02 = ww + xx - yy - zz, 2 * (x * y - w * z), 2 * (x * z + w * y)
        r10, r11, r12 = 2 * (x * y + w * z), ww - xx + yy - zz, 2 * (y * z - w * x)
        r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), ww - xx - yy + zz
        b = body[u]
        xfrc[b, 0] = r02 * f
        xfrc[b, 1] = r12 * f
        xfrc[b, 2] = r22 * f
        tx, ty = my, -mx  # body-frame torque (m_y, -m_x, yaw)
        xfrc[b, 3] = r00 * tx + r01 * ty + r02 * mz
        xfrc[b, 4] = r10 * tx + r11 * ty + r12 * mz
        xfrc[b, 5] = r20 * tx + r21 * ty + r22 * mz
    for j in range(act.shape[0]):
        c = ctrl[j]
        c = 0.0 if c < 0.0 else (fmax if c > fmax else c)
        act[j] += (c - act[j]) / tau * dt


@njit(cache=True)
def run_steps(k0, k1, fn, m_addr, d_addr, ncon, warn, warn_idx, tnow, qpos, qvel, ctrl, act, n,
              pos_sp, vel_sp, acc_sp, yaw_sp, P, I, S, L, count, every, dt, limits, R, W):
    """Physics steps k0 <= k < k1 of the closed loop -> (code, k).

    DONE, k1: all steps ran. DIVERGED, k: the state at the log tick k (before its step) failed the
    divergence check. CONTACT, k: step k ran and left contacts (ncon > 0) for Python to classify.
    every = (plan_every, log_every, rate_every); L = the log's state columns; count[0] its row count;
    R = (efficiency, body, arm, yaw, (tau, thrust_max), xfrc_applied): the rotors (`swarm_mj.loop.rotors`).
    W = (gust (K, 3), steady wind (3,), mjOption.wind (3,) view): turbulence, wind = steady + gust[k] for k < K.
    """
    q2 = qpos.reshape(n, 7)
    v2 = qvel.reshape(n, 6)
    pos, quat, vel, omega = q2[:, 0:3], q2[:, 3:7], v2[:, 0:3], v2[:, 3:6]
    lt, lqpos, lpos, lvel, lquat, lomega, lcmd, lthrust, lpsp = L
    target = S[S_TARGET]
    plan_every, log_every, rate_every = every[0], every[1], every[2]
    eff, body, arm, yaw, motor, xfrc = R
    tau, fmax = motor[0], motor[1]
    gust, steady, wind = W
    for k in range(k0, k1):
        if k % rate_every == 0:
            cascade_tick(k // rate_every, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp,
                         (k % plan_every) * dt, P, I, S)
        if k % log_every == 0:
            i = count[0]
            if i < lt.shape[0]:  # element loops: slice assignment would allocate temporaries
                lt[i] = tnow[0]
                for j in range(qpos.shape[0]):
                    lqpos[i, j] = qpos[j]
                for u in range(n):
                    for c in range(3):
                        lpos[i, u, c] = q2[u, c]
                        lvel[i, u, c] = v2[u, c]
                        lomega[i, u, c] = v2[u, 3 + c]
                        lpsp[i, u, c] = target[u, c]
                    for c in range(4):
                        lquat[i, u, c] = q2[u, 3 + c]
                        lcmd[i, u, c] = ctrl[4 * u + c]
                        lthrust[i, u, c] = act[4 * u + c]
                count[0] = i + 1
            if _bad_state(qpos, qvel, vel, pos, warn, warn_idx, limits[0], limits[1]):
                return DIVERGED, k
        _rotor_step(q2, ctrl, act, eff, body, arm, yaw, tau, fmax, xfrc, dt)
        if k < gust.shape[0]:
            for c in range(3):
                wind[c] = steady[c] + gust[k, c]
        _mj_step(fn, m_addr, d_addr)
        if ncon[0] > 0:
            return CONTACT, k
    return DONE, k1


@njit(cache=True)
def _fill_setpoints(c0, c1, S3, L3, S1, L1, active, l_active):
    """Log rows c0..c1-1 get the planner's setpoint columns (`RunLog.fill_setpoints`): S3 = (vel_sp,
    slots, virtual_target) (n, 3) into L3 (rows, n, 3), S1 = (yaw_sp, formation_error) (n,) into L1."""
    for i in range(c0, c1):
        for j in range(len(S3)):
            src, dst = S3[j], L3[j]
            for u in range(src.shape[0]):
                for c in range(3):
                    dst[i, u, c] = src[u, c]
        for j in range(len(S1)):
            src1, dst1 = S1[j], L1[j]
            for u in range(src1.shape[0]):
                dst1[i, u] = src1[u]
        for u in range(active.shape[0]):
            l_active[i, u] = active[u]


@njit(cache=True)
def run_ticks(k0, n_steps, F, G, PT, PP, PR, SP, fn, m_addr, d_addr, ncon, warn, warn_idx, tnow, qpos, qvel, ctrl,
              act, n, pos_sp, vel_sp, acc_sp, yaw_sp, P, I, S, L, count, every, dt, limits, R, W):
    """Planner periods from the period boundary k0, each opened by the planner's fused tick
    (`swarm_mj.controllers.planning.planner_tick.planner_tick` on its table PT, parameters PP and state PR) and
    flown by `run_steps`, for as long as the policy (`Simulation`) would have nothing to do between
    them -> (code, k, events).

    EVENT, k, ev: the tick at k returned the events ev (Python handles them; the period is not flown).
    CONTACT or DIVERGED, kr, 0: as `run_steps` returns them, inside the period that began at count[1]'s
    log row. TAIL, k, 0: the period ending at k is flown and its setpoint columns written, and the
    policy has work at k: the time limit (k >= n_steps), a motor fault due (time >= F[0]), the goal
    (`within_goal` of the true positions and G = (goal slots, tolerance^2), when tolerance^2 >= 0) or a
    simulated second's progress report (F[1] > 0: the log's rows crossed a multiple of F[1]).
    SP = ((vel_sp, slots, virtual_target), (yaw_sp, formation_error), vt_active): the planner's output
    arrays, with the log's columns of each in L's tail (see `CompiledSteps.ticks`)."""
    q2 = qpos.reshape(n, 7)
    v2 = qvel.reshape(n, 6)
    pos, vel = q2[:, 0:3], v2[:, 0:3]
    plan_every = every[0]
    S3, S1, active, L3, L1, l_active = SP
    slots, tol2 = G
    k = k0
    while k < n_steps:
        ev = planner_tick(PT, PP, PR, tnow[0], pos, vel)
        if ev != 0:
            return EVENT, k, ev
        k_end = min(k + plan_every, n_steps)
        c0 = count[0]
        count[1] = c0
        code, kr = run_steps(k, k_end, fn, m_addr, d_addr, ncon, warn, warn_idx, tnow, qpos, qvel, ctrl, act, n,
                             pos_sp, vel_sp, acc_sp, yaw_sp, P, I, S, L, count, every, dt, limits, R, W)
        if code != DONE:
            return code, kr, 0
        _fill_setpoints(c0, count[0], S3, L3, S1, L1, active, l_active)
        k = k_end
        if (k >= n_steps or tnow[0] >= F[0] - 1e-9 or (tol2 >= 0.0 and within_goal(pos, slots, tol2))
                or (F[1] > 0.0 and count[0] // int(F[1]) > c0 // int(F[1]))):
            return TAIL, k, 0
    return TAIL, k, 0


@lru_cache(maxsize=1)
def _mj_step_address() -> int:
    here = os.path.dirname(mujoco.__file__)
    libs = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib"))
                  + glob.glob(os.path.join(here, "mujoco.dll")))
    if not libs:
        raise RuntimeError(f"no MuJoCo C library in {here}")
    lib = ctypes.CDLL(libs[0])
    return int(ctypes.cast(lib.mj_step, ctypes.c_void_p).value)


def _field_views(d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ncon int32[1], time float64[1], warning counters int32[nwarning]) viewing `d`'s struct in place.

    mjData's header (mjdata.h): ... warning[mjNWARNING], timer[mjNTIMER], int ncon, ...; double time,
    double energy[2]. The binding hands out views of `timer` and `energy`, which locate the two.
    """
    base = d._address
    dur = d.timer.duration  # (mjNTIMER,) strided view: its stride is sizeof(mjTimerStat)
    off_ncon = dur.__array_interface__["data"][0] - base + dur.strides[0] * dur.shape[0]  # just past timer[]
    off_time = d.energy.__array_interface__["data"][0] - base - 8  # just before energy[]
    ncon = np.ctypeslib.as_array((ctypes.c_int32 * 1).from_address(base + off_ncon))
    tnow = np.ctypeslib.as_array((ctypes.c_double * 1).from_address(base + off_time))
    return ncon, tnow, d.warning.number


@lru_cache(maxsize=1)
def availability() -> str:
    """'' when the compiled engine works in this process, else why not (checked once on a probe model)."""
    try:
        _mj_step_address()
        m = mujoco.MjModel.from_xml_string(
            "<mujoco><option timestep='0.002'/><worldbody><geom type='plane' size='1 1 .1'/>"
            "<body pos='0 0 0.5'><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
        d = mujoco.MjData(m)
        ncon, tnow, warn = _field_views(d)
        mujoco.mj_forward(m, d)
        seen = []
        for _ in range(400):  # falls onto the plane: ncon goes 0 -> 1
            mujoco.mj_step(m, d)
            seen.append((int(ncon[0]) == d.ncon, float(tnow[0]) == d.time))
        if not all(a and b for a, b in seen) or d.ncon == 0 or warn.shape[0] != len(d.warning):
            return "the mjData fields ncon/time could not be located in this MuJoCo build"
    except Exception as e:  # noqa: BLE001 - any failure means: use the NumPy loop
        return f"{type(e).__name__}: {e}"
    return ""


class CompiledSteps:
    """The inner steps of `swarm_mj.loop.inner_steps` in one numba call per planner period: everything
    `run_steps` needs about one Simulation (public attributes only), gathered once per run."""

    def __init__(self, sim) -> None:
        m, d = sim.model, sim.data
        self.sim = sim
        self.twin = sim.controller.compiled()  # the fused tick's compiled state, on the controller's arrays
        self.fn, self.m_addr, self.d_addr = _mj_step_address(), m._address, d._address
        self.ncon, self.tnow, self.warn = _field_views(d)
        self.warn_idx = np.asarray([int(w) for w in INSTABILITY], np.int64)
        self.every = np.array([sim.plan_every, sim.log_every, sim.ctl_every], np.int64)
        self.limits = np.array([MAX_SPEED_MPS, MAX_ALTITUDE_M])
        self.count = np.zeros(2, np.int64)  # the log's row count; [1]: the row `run_ticks`' last period began at

        self._call = run_steps  # the dispatcher; `warm` swaps in the compiled entry point
        self._log = None
        self._src, self._same = None, False

    def warm(self, sp, log) -> None:
        """Load (or compile, the first time: `swarm_mj.jit_notice` says so) the kernel for these argument
        types, then call its entry point directly: the dispatcher's type check of ~40 arguments costs
        more than the unboxing (15 vs 6 us a call here)."""
        args = self._args(0, 0, sp, log)
        run_steps(*args)
        try:
            sig = tuple(run_steps.typeof_pyval(a) for a in args)
            self._call = run_steps.overloads[sig].entry_point
        except (AttributeError, KeyError):  # another numba: keep the dispatcher
            self._call = run_steps

    def _args(self, k0: int, k1: int, sp, log) -> tuple:
        """run_steps' arguments. Everything but k0, k1 and the setpoint arrays is fixed for the run and
        built once; the setpoint arrays are converted once while the planner hands back the same
        float64 arrays every tick (the built-in planner does), else every tick."""
        if self._log is not log:
            self._log = log
            d, sim = self.sim.data, self.sim
            L = (log.t, log.qpos, log.pos, log.vel, log.quat, log.omega, log.rotor_cmd, log.rotor_thrust, log.pos_sp)
            self._head = (self.fn, self.m_addr, self.d_addr, self.ncon, self.warn, self.warn_idx, self.tnow, d.qpos,
                          d.qvel, sim.ctrl.reshape(-1), sim.act.reshape(-1), sim.n)
            r = sim.rotors.rotors
            rotors = (sim.efficiency.reshape(-1), r.body, r.arm, r.yaw, np.array([r.tau, r.thrust_max]),
                      d.xfrc_applied)
            self._tail = (self.twin.params, self.twin.ints, self.twin.state, L, self.count, self.every,
                          sim.rates.physics_dt, self.limits, rotors, (sim.gust, sim.wind_steady, sim.model.opt.wind))
            self._src = None
        src = (sp.pos_sp, sp.vel_sp, sp.acc_sp, sp.yaw_sp)
        old = self._src
        if old is None or not self._same or any(a is not b for a, b in zip(src, old)):
            self._conv = tuple(_f64(a) for a in src)
            self._same = all(c is a for c, a in zip(self._conv, src))  # no copies: safe to reuse next tick
            self._src = src
        return (k0, k1, *self._head, *self._conv, *self._tail)

    def steps(self, k0: int, k1: int, sp, log) -> tuple[int, int]:
        """Physics steps k0..k1-1 with setpoints `sp`; the log's state rows are filled in place."""
        self.count[0] = log.count
        code, k = self._call(*self._args(k0, k1, sp, log))
        log.count = int(self.count[0])
        return code, k

    def warm_ticks(self, log) -> None:
        """Load (or compile) `run_ticks` for this run's argument types, on stand-ins of the planner's
        arrays (their types are fixed), without flying a step."""
        n = self.sim.n
        f3, f1 = np.zeros((n, 3)), np.zeros(n)
        sp = ((f3, f3, f3), (f1, f1), np.zeros(n, np.bool_), (log.vel_sp, log.slots, log.virtual_target),
              (log.yaw_sp, log.formation_error), log.vt_active)
        args = self._args(0, 0, _Stand(f3, f1), log)[2:]
        run_ticks(0, 0, np.zeros(2), (np.zeros((n, 3)), -1.0), np.zeros((1, 4), np.int64), np.zeros(1), np.zeros(1),
                  sp, *args)
        self._src = None  # the stand-in setpoints are not the flight's

    def ticks(self, k0: int, n_steps: int, tick, reached, progress_rows: int, faults, log) -> tuple[int, int, int, int]:
        """`run_ticks` from the period boundary k0: planner periods opened by the fused planner tick
        `tick` (a `swarm_mj.controllers.planning.fused_tick.FusedTick`: its table, parameters and state record),
        until the policy has work -> (code, k, events, the log row its last period began at).
        reached: a `swarm_mj.loop.goal.GoalCheck` or None; progress_rows: the log rows between two progress
        reports (0: none); faults: the pending (t, rotor, efficiency) list, in time order."""
        out = tick.st.out
        args = self._args(k0, k0, out, log)[2:]
        if reached is None:
            goal = (np.zeros((0, 3)), -1.0)
        else:
            goal = (reached.slots, reached.tol2)
        F = np.array([faults[0][0] if faults else np.inf, float(progress_rows)])
        sp = ((out.vel_sp, out.slots, out.virtual_target), (out.yaw_sp, out.formation_error), out.vt_active,
              (log.vel_sp, log.slots, log.virtual_target), (log.yaw_sp, log.formation_error), log.vt_active)
        self.count[0] = log.count
        code, k, ev = run_ticks(k0, n_steps, F, goal, tick.table, tick.params, tick.st.rec, sp, *args)
        log.count = int(self.count[0])
        return code, k, ev, int(self.count[1])


class _Stand:
    """Setpoint arrays of the right types, for `warm_ticks`."""

    def __init__(self, f3: np.ndarray, f1: np.ndarray) -> None:
        self.pos_sp = self.vel_sp = self.acc_sp = f3
        self.yaw_sp = f1


def _f64(a) -> np.ndarray:
    """A C-contiguous float64 array (the same object when it already is one)."""
    return np.ascontiguousarray(a, dtype=np.float64)
