"""[comms]: what each UAV knows of the others, through links with latency, loss and a range.

Every planner tick each UAV broadcasts its state (position, velocity, the time). On the directed
link j -> i a message arrives ``latency_s`` later (rounded to whole planner ticks: the delay is
`delay_ticks` x the planner period, `latency_effective_s`), unless it is dropped (probability
``loss``, independently per link and message, from the run's seeded stream) or the two UAVs were
more than ``range_m`` apart when it was sent. The receiver keeps the last message that arrived
(`CommsBoard.pos/vel/t_sent/ok`, (n, n, ...): row i = what UAV i knows); a UAV knows its own state
exactly. Before a link's first message the receiver knows the start layout (the mission plan).
`extrapolated(t)` dead-reckons each message to the receiver's present along the velocity it carried:
ORCA and the CBF filter use it (a received state is known to be old by its time stamp).

The planner sees neighbours only through the board (`CommsLink` wraps the run's planner):
- a planner with a ``comms`` attribute (ORCA, the CBF filter) reads the board per receiver;
- a planner without one (the built-in APF planner: one vectorised computation for the swarm) is
  given, for every UAV j, the state of j as received over the link to its first child in the
  information tree (the link a follower steers by; a leaf's row is its own state); a CBF filter
  around it still uses the true own states and the per-receiver board for its barriers. Its own
  formation and repulsion terms then see that delayed row too: a harsher reading than per-receiver
  views, declared as such in docs/baselines.md.
"""

from __future__ import annotations

import numpy as np

from swarm_mj.loop.disturbances import STREAM_COMMS, CommsSpec, rng_for


class CommsBoard:
    """Last delivered messages per directed link, updated once per planner tick."""

    def __init__(self, spec: CommsSpec, n: int, dt: float, seed: int) -> None:
        self.spec, self.n, self.dt = spec, n, float(dt)
        self.delay_ticks = int(round(spec.latency_s / self.dt))
        self.latency_effective_s = self.delay_ticks * self.dt
        self.rng = rng_for(seed, STREAM_COMMS)
        d = self.delay_ticks + 1
        self._hist_pos = np.zeros((d, n, 3))
        self._hist_vel = np.zeros((d, n, 3))
        self._hist_t = np.zeros(d)
        self.pos = np.zeros((n, n, 3))
        self.vel = np.zeros((n, n, 3))
        self.t_sent = np.zeros((n, n))
        self.ok = ~np.eye(n, dtype=bool)  # i has a message (or the plan) of j
        self._ext = np.zeros((n, n, 3))
        self._eye = np.eye(n, dtype=bool)
        self.sent = self.delivered = 0
        self.tick = 0
        self.age_sum = 0.0
        self.age_max = 0.0

    def reset(self, pos: np.ndarray) -> None:
        self.pos[:] = pos[None, :, :]
        self.vel[:] = 0.0
        self.t_sent[:] = 0.0
        self._hist_pos[:] = pos[None]
        self._hist_vel[:] = 0.0
        self._hist_t[:] = 0.0
        self.tick = 0
        self.sent = self.delivered = 0
        self.age_sum = self.age_max = 0.0

    def update(self, t: float, pos: np.ndarray, vel: np.ndarray) -> None:
        """Send this tick's states; deliver the messages sent delay_ticks ago that survive."""
        d = self.delay_ticks + 1
        slot = self.tick % d
        self._hist_pos[slot] = pos
        self._hist_vel[slot] = vel
        self._hist_t[slot] = t
        self.tick += 1
        n = self.n
        if self.tick > self.delay_ticks:  # the message sent delay_ticks ago arrives now
            old = (self.tick - 1 - self.delay_ticks) % d
            p_old = self._hist_pos[old]
            arrive = self.rng.random((n, n)) >= self.spec.loss
            if np.isfinite(self.spec.range_m):
                sep = np.linalg.norm(p_old[:, None, :] - p_old[None, :, :], axis=2)
                arrive &= sep <= self.spec.range_m
            arrive &= ~self._eye
            i, j = np.nonzero(arrive)
            self.pos[i, j] = p_old[j]
            self.vel[i, j] = self._hist_vel[old][j]
            self.t_sent[i, j] = self._hist_t[old]
            self.sent += n * (n - 1)
            self.delivered += len(i)
        idx = np.arange(n)
        self.pos[idx, idx] = pos  # own state: exact
        self.vel[idx, idx] = vel
        self.t_sent[idx, idx] = t
        age = (t - self.t_sent)[~self._eye]
        if age.size:
            self.age_sum += float(age.mean())
            self.age_max = max(self.age_max, float(age.max()))

    def extrapolated(self, t: float, extra: float = 0.0) -> np.ndarray:
        """(n, n, 3): each last message dead-reckoned to t + extra along its own velocity (a receiver's
        best estimate of where the sender is; its own row: exact, plus extra along its velocity)."""
        np.multiply(self.vel, (t + extra - self.t_sent)[:, :, None], out=self._ext)
        self._ext += self.pos
        return self._ext

    def record(self) -> dict:
        return {"latency_s": self.spec.latency_s, "latency_effective_s": round(self.latency_effective_s, 4),
                "loss": self.spec.loss, "range_m": self.spec.range_m if np.isfinite(self.spec.range_m) else None,
                "delivered_fraction": round(self.delivered / self.sent, 4) if self.sent else None,
                "message_age_mean_s": round(self.age_sum / max(self.tick, 1), 4),
                "message_age_max_s": round(self.age_max, 4)}


class CommsLink:
    """The run's planner behind the comms board (see the module docstring); itself a `Planner`."""

    def __init__(self, inner, board: CommsBoard, parents: np.ndarray) -> None:
        self.inner, self.board = inner, board
        self.name = getattr(inner, "name", type(inner).__name__)
        n = board.n
        parents = np.asarray(parents, int)
        self._via = np.arange(n)  # UAV j's row comes from the link j -> its first child
        for j in range(n):
            kids = np.flatnonzero(parents == j + 1)
            if len(kids):
                self._via[j] = kids[0]
        self._layers = []
        layer = inner
        while layer is not None:  # every wrapped layer that reads a board gets this one
            if "comms" in getattr(layer, "__dict__", {}):
                layer.comms = board
                self._layers.append(layer)
            layer = layer.__dict__.get("inner") if hasattr(layer, "__dict__") else None
        self._per_receiver = bool(self._layers) and self._layers[-1] is self._innermost(inner)
        self._view_pos = np.zeros((n, 3))
        self._view_vel = np.zeros((n, 3))
        self._pass_view = False  # a filter outside a vectorised planner: it keeps the true own states
        if not self._per_receiver and "inner_view" in getattr(inner, "__dict__", {}):
            inner.inner_view = (self._view_pos, self._view_vel)
            self._pass_view = True

    @staticmethod
    def _innermost(p):
        while hasattr(p, "__dict__") and "inner" in p.__dict__:
            p = p.__dict__["inner"]
        return p

    def __getattr__(self, name):
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, pos: np.ndarray) -> None:
        self.board.reset(np.asarray(pos, float))
        self.inner.reset(pos)

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray):
        b = self.board
        b.update(t, np.asarray(pos, float), np.asarray(vel, float))
        if self._per_receiver:
            return self.inner.step(t, pos, vel)
        j = np.arange(b.n)
        self._view_pos[:] = b.pos[self._via, j]
        self._view_vel[:] = b.vel[self._via, j]
        if self._pass_view:
            return self.inner.step(t, pos, vel)
        return self.inner.step(t, self._view_pos, self._view_vel)

    def extra_metrics(self) -> dict:
        inner = self.inner
        out = inner.extra_metrics() if callable(getattr(type(inner), "extra_metrics", None)) else {}
        return out | {"comms": self.board.record()}
