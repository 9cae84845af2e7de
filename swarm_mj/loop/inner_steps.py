"""The physics steps between two planner ticks: the seam between the loop's policy and its engine.

`Simulation.step` (the policy: planner tick, faults, goal, contacts, divergence, log, result) hands
every planner period to one inner-steps object, chosen per run (`swarm_mj.loop.sim.INNER_STEPS` by the
engine's name, or given to `Simulation.begin(inner=...)`). An inner-steps object has

    warm(sp, log)                  before the flight's clock starts (load or compile what it runs)
    steps(k0, k1, sp, log) -> (code, k)

and runs, for each physics step k0 <= k < k1 of the run with the setpoints `sp`: the controller at
its rate, at the log rate a log row (`RunLog.record`: the state columns and the
tracked position) and the divergence test, the rotors, one `mj_step`, the state estimate of the new state, and a contact test. It returns
DONE, k1 when all ran; DIVERGED, k when the state at the log tick k (before its step) failed the
divergence test; CONTACT, k when step k left contacts for the policy to classify (it then resumes
at k + 1). The planner's setpoint columns of the log are the policy's.

`InterpretedSteps` here is the NumPy reference (engine "numpy"); `swarm_mj.loop.engine.CompiledSteps`
runs the same steps in one numba call (engine "compiled", the default).
"""

from __future__ import annotations

import mujoco
import numpy as np

from swarm_mj.loop.health import diverged_reason

DONE, DIVERGED, CONTACT = 0, 1, 2  # the codes `steps` returns
EVENT, TAIL = 3, 4  # and those of the compiled engine's `ticks` (swarm_mj.loop.engine.run_ticks)


class InterpretedSteps:
    """The inner steps in Python and NumPy: any controller, sensor noise, a debugger steps through it."""

    def __init__(self, sim) -> None:
        self.sim = sim

    def warm(self, sp, log) -> None:
        pass

    def steps(self, k0: int, k1: int, sp, log) -> tuple[int, int]:
        s = self.sim
        m, d, est, drive, rotors = s.model, s.data, s.estimator, s.drive, s.rotors
        noisy, step = est.enabled, mujoco.mj_step
        ctl_every, plan_every, log_every, dt = s.ctl_every, s.plan_every, s.log_every, s.rates.physics_dt
        pos, vel, quat, omega, ctrl, act, target = s.pos, s.vel, s.quat, s.omega, s.ctrl, s.act, drive.target
        gust, n_gust, wind = s.gust, s.gust.shape[0], m.opt.wind
        if noisy and k0 == 0:  # the flight's first estimate of its own (the planner's first call saw reset's)
            est.update()
        for k in range(k0, k1):
            if k % ctl_every == 0:  # the setpoint's age lets the controller extrapolate it between planner ticks
                drive.tick(k // ctl_every, d.time, sp, (k % plan_every) * dt)
            if k % log_every == 0:  # the state at t_k with the targets the controller just formed for t_k
                log.record(d.time, d.qpos, pos, vel, quat, omega, ctrl, act, target)
                if diverged_reason(d, pos, vel):
                    return DIVERGED, k
            rotors.step()
            if k < n_gust:  # turbulence: the steady wind plus this step's gust (swarm_mj.loop.dryden)
                np.add(s.wind_steady, gust[k], out=wind)
            step(m, d)
            if noisy:  # the estimate of the state after the step: the planner's at a tick, the controller's next
                est.update()
            if d.ncon:
                return CONTACT, k
        return DONE, k1
