"""Is the flight still physical, and what touched what: the loop's two judgements of the state.

`diverged_reason` is the divergence test with the sentence the result gives (the compiled inner loop
runs the same test in numba, `swarm_mj.loop.engine._bad_state`, and asks this one for the sentence);
`ContactTracker` turns MuJoCo's contact list into `ContactEvent`s, one per touch that starts.
"""

from __future__ import annotations

import mujoco
import numpy as np

from swarm_mj.limits import MAX_ALTITUDE_M, MAX_SPEED_MPS  # beyond these a UAV has diverged
from swarm_mj.loop.log import ContactEvent

# MuJoCo's own evidence of a blow-up (the model disables its auto-reset, so the counters stay set)
INSTABILITY = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
               mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)


def diverged_reason(d: mujoco.MjData, pos: np.ndarray, vel: np.ndarray) -> str:
    """A reason when the state is no longer physical, else ''. pos, vel: (n, 3) true states (MjData views)."""
    if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
        return f"non-finite state at t = {d.time:.3f} s"
    speed = np.sqrt(np.einsum("ij,ij->i", vel, vel))
    if speed.max() > MAX_SPEED_MPS:
        return f"uav{int(speed.argmax()) + 1} speed {speed.max():.1f} m/s > {MAX_SPEED_MPS} m/s at t = {d.time:.3f} s"
    if pos[:, 2].max() > MAX_ALTITUDE_M:
        return f"uav{int(pos[:, 2].argmax()) + 1} above {MAX_ALTITUDE_M} m at t = {d.time:.3f} s"
    for w in INSTABILITY:
        if d.warning[w].number > 0:
            # MuJoCo resets the state when it meets NaN/Inf, so its warning counter is the evidence
            return f"MuJoCo found the simulation unstable ({w.name}) at t = {d.time:.3f} s"
    return ""


class ContactTracker:
    """Contacts that involve a UAV geom, each recorded once, when it starts (a touch that persists
    over several steps is one event). UAV i is the tree under free joint i."""

    def __init__(self, model: mujoco.MjModel, n_uav: int) -> None:
        root = model.body_rootid[model.geom_bodyid]
        uav_of_body = {model.jnt_bodyid[i]: i for i in range(n_uav)}
        self.geom_uav = np.array([uav_of_body.get(int(r), -1) for r in root])  # geom id -> UAV index or -1
        self.geom_names = [model.geom(i).name or f"geom{i}" for i in range(model.ngeom)]
        self.active: set[tuple[int, int]] = set()  # the pairs touching after the last checked step

    def clear(self) -> None:
        """A step without contacts ran: every touch has ended."""
        self.active.clear()

    def check(self, d: mujoco.MjData, events: list[ContactEvent]) -> bool:
        """Append the touches that start at this step to `events`; True if any started."""
        gu, names = self.geom_uav, self.geom_names
        con = d.contact
        g1s, g2s, dists = con.geom1, con.geom2, con.dist
        now: set[tuple[int, int]] = set()
        started = False
        for j in range(d.ncon):
            g1, g2, dist = int(g1s[j]), int(g2s[j]), float(dists[j])
            if dist > 0.0 or (gu[g1] < 0 and gu[g2] < 0):
                continue
            key = (g1, g2) if g1 < g2 else (g2, g1)
            if key in now:  # MuJoCo gives a pair several contact points at once: one event per pair
                continue
            now.add(key)
            if key not in self.active:
                a, b = (g1, g2) if gu[g1] >= 0 else (g2, g1)
                events.append(ContactEvent(t=float(d.time), a=names[a], b=names[b]))
                started = True
        self.active = now
        return started
