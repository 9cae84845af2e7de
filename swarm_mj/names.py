"""The names the project's choices go by, as types, and the rule of a successful run.

Import-free (only the standard library's `enum`): the command line builds its options from them
before NumPy or MuJoCo loads. Each is a `StrEnum` (a `str` and an `Enum`): a member equals its
string (`RunStatus.REACHED == "reached"`) and is written as it (json, f-strings, TOML), so
metrics.json, the logs and the messages stay what they were when these were plain strings.
"""

from __future__ import annotations

from enum import StrEnum


class RunStatus(StrEnum):
    """How a flight ended (metrics.json "status")."""

    REACHED = "reached"  # every UAV at its goal slot within the tolerance
    TIMEOUT = "timeout"  # the duration ran out (or the caller stopped the run)
    COLLISION = "collision"  # a contact with an obstacle, the ground or another UAV
    DIVERGED = "diverged"  # the state left the simulator's bounds (speed, altitude, NaN)


def run_ok(status: str, contacts: int) -> bool:
    """A run succeeded: the goal reached with no contact (the command's exit status 0, `Run.ok`)."""
    return status == RunStatus.REACHED and contacts == 0


def exit_status(status: str, contacts: int) -> int:
    """0 for a run that succeeded (`run_ok`), 1 for one that completed and failed."""
    return 0 if run_ok(status, contacts) else 1


class Engine(StrEnum):
    """How the physics steps between two planner ticks and the planner's stages run."""

    COMPILED = "compiled"  # numba (the default)
    NUMPY = "numpy"  # interpreted: the NumPy reference


class Camera(StrEnum):
    """The video's camera (--camera)."""

    OVERVIEW = "overview"
    CHASE = "chase"
    TOP = "top"


class Controller(StrEnum):
    """The built-in flight controllers (--controller, [controller] kind); plug-ins add their own names."""

    CASCADE = "cascade"  # PX4-style cascade (the default)
    SE3 = "se3"  # geometric SE(3) tracking, Lee et al. 2010


class Planner(StrEnum):
    """The built-in planner kinds (--planner, [planner] kind); plug-ins add their own names.

    = swarm_mj.controllers.planning.planner_config.KINDS, which the flight software keeps itself (it never
    imports swarm_mj); tests/test_names.py holds the two equal."""

    IMPROVED = "improved"
    TRADITIONAL = "traditional"


class Baseline(StrEnum):
    """--planner names that are not SwarmPlanner kinds (swarm_mj.campaign.baselines)."""

    ORCA = "orca"


class Dynamics(StrEnum):
    """What flies (--dynamics): the MuJoCo rigid body, or the paper's point masses (swarm_mj.loop.point)."""

    RIGID = "rigid"
    POINT = "point"  # first order
    POINT_ACCEL = "point-accel"  # second order, limited
    POINT_LAG = "point-lag"  # second order + motor lag


def values(kind: type[StrEnum]) -> tuple[str, ...]:
    """The members' strings, in order (argparse choices, messages)."""
    return tuple(m.value for m in kind)
