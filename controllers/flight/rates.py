"""The loop rates, in one place: physics step, rate / attitude / position loops, planner, log.

Everything else derives from `RATES` (or a `LoopRates` handed in): the MuJoCo model's timestep
(`swarm_mj.model.world`), the simulator's decimations (`swarm_mj.loop.sim`) and the cascade's loop periods
(`swarm_mj.controllers.flight.cascade`). Every loop runs by decimation of the physics step, so each rate
must divide the physics rate exactly; the attitude and position loops are decimated from the rate
loop, so they must divide the rate loop's rate too. Anything else is refused when the object is made.
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class LoopRates:
    physics_hz: int = 500  # one MuJoCo step
    rate_hz: int = 500  # body-rate PID + mixer
    attitude_hz: int = 250
    position_hz: int = 100  # position P + velocity PID
    planner_hz: int = 50
    log_hz: int = 100

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ValueError(f"LoopRates: {f.name} = {v!r} must be a whole number of Hz > 0")
        for name in ("rate_hz", "planner_hz", "log_hz"):
            _check_divides(name, getattr(self, name), "physics_hz", self.physics_hz)
        for name in ("attitude_hz", "position_hz"):
            _check_divides(name, getattr(self, name), "rate_hz", self.rate_hz)

    @property
    def physics_dt(self) -> float:
        """s, the MuJoCo timestep."""
        return 1.0 / self.physics_hz

    @property
    def rate_dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def planner_dt(self) -> float:
        return 1.0 / self.planner_hz

    @property
    def log_dt(self) -> float:
        return 1.0 / self.log_hz

    def steps(self, loop: str) -> int:
        """Physics steps between two ticks of `loop` ("rate", "attitude", "position", "planner", "log")."""
        return self.physics_hz // getattr(self, f"{loop}_hz")


def _check_divides(name: str, hz: int, base_name: str, base_hz: int) -> None:
    if base_hz % hz:
        ok = ", ".join(str(d) for d in range(1, base_hz + 1) if base_hz % d == 0)
        raise ValueError(f"LoopRates: {name} = {hz} Hz is not an integer divisor of {base_name} = {base_hz} Hz "
                         f"({base_hz} / {hz} = {base_hz / hz:.3g}); use one of {ok}")


RATES = LoopRates()  # the rates the simulator, the world and the controllers use unless told otherwise
