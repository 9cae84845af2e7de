"""The errors the simulator raises for bad input, and for runs that cannot be started.

`InputError` is what the command line turns into one line on stderr and exit status 2. Its
message always says what to fix: which file, which key, which value, and what is wrong.
"""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad user input (a scenario file, a command-line argument, an unusable environment)."""

    def __init__(self, message: str, *, file: str | Path | None = None, key: str | None = None) -> None:
        self.file = None if file is None else str(file)
        self.key = key
        self.problem = message
        parts = []
        if self.file is not None:
            parts.append(self.file)
        if key is not None:
            parts.append(f"key '{key}'")
        parts.append(message)
        super().__init__(": ".join(parts))


class PlannerError(InputError):
    """A user's planner object failed: a call raised, or returned what the protocol does not allow.
    The message names the object, the call and what came back (swarm_mj.controllers.protocols.Planner)."""


class ControllerError(InputError):
    """A user's controller object failed: a call raised, or returned what the protocol does not allow.
    The message names the object, the call and what came back (swarm_mj.controllers.protocols.Controller)."""
