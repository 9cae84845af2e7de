"""`Range`: the accepted interval of one numeric scenario key, with its unit and its reason.

Import-free, so that both the table of every key's range (swarm_mj.limits.RANGES) and the obstacle
shapes that contribute their own keys' rows (swarm_mj.shapes) can hold them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    lo: float
    hi: float
    unit: str
    why: str
    lo_open: bool = False  # True: lo itself is refused (the value must be > lo)

    def contains(self, x: float) -> bool:
        return (x > self.lo if self.lo_open else x >= self.lo) and x <= self.hi

    def text(self) -> str:
        def f(v: float) -> str:
            return str(v) if isinstance(v, int) else f"{v:g}"

        return f"{'>' if self.lo_open else '>='} {f(self.lo)} and <= {f(self.hi)}{' ' + self.unit if self.unit else ''}"
