"""The flight's progress bar on stderr (`swarm-mj run`): simulated seconds flown and, while numba compiles
(the first run after an install or a change of the code), how far the one-time compile is.

The compile is not flight time: the bar's clock skips the seconds numba spent compiling (its start
and last-print times move on by them), so its rate and ETA are the flight's own, not an hour's (the
first second of a first run includes tens of seconds of compiling). The compile's one-line notice and its total are
`swarm_mj.jit_notice`'s.
"""

from __future__ import annotations

import sys

from swarm_mj import jit_notice


class FlightBar:
    """A tqdm bar of `total_s` simulated seconds; call it with the simulated time (the run's progress callback)."""

    def __init__(self, total_s: float, desc: str, file=None) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=round(total_s), unit="sim s", desc=desc, leave=False, file=file or sys.stderr)
        self.done = 0  # whole simulated seconds shown
        self.compile_s = jit_notice.compiled()[1]  # numba's compile seconds (since its last report) so far:
        # those before the bar existed were never on its clock
        self.skip_s = 0.0  # compile seconds not yet taken off the bar's clock
        self._remove = jit_notice.on_compiled(self._compiled)

    def _compiled(self, functions: int, seconds: float) -> None:
        self.skip_s += seconds - self.compile_s if seconds >= self.compile_s else seconds  # (a report resets it)
        self.compile_s = seconds
        s = "" if functions == 1 else "s"
        self.bar.set_postfix_str(f"compiling numba kernels: {functions} function{s}, {seconds:.0f} s", refresh=True)

    def __call__(self, t: float) -> None:
        k = int(t)
        if k <= self.done:
            return
        if self.skip_s:  # the compile is behind us: out of the bar's elapsed time, rate and ETA
            self.bar.start_t += self.skip_s
            self.bar.last_print_t += self.skip_s
            self.skip_s = 0.0
            self.bar.set_postfix_str("", refresh=False)
        self.bar.update(k - self.done)
        self.done = k

    def close(self) -> None:
        self._remove()
        self.bar.close()
