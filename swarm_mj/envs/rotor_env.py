"""`swarm_mj/RotorControl-v0`: one UAV, its four rotor thrusts as the action (docs/envs.md).

For learning or testing a flight controller against the simulator's own dynamics: the same
airframe, rotor lag and wrench, MuJoCo physics, contacts and divergence checks as the swarm runs.

    env = gymnasium.make("swarm_mj/RotorControl-v0", control_hz=100)
    env = gymnasium.make("swarm_mj/RotorControl-v0", airframe="crazyflie2")   # or a parameter file

Action: (4,) float32 rotor commands in [0, 1], the commanded thrust over thrust_max (so hover is
hover_thrust / thrust_max), in the airframe's rotor order (fl, fr, rl, rr); held for 1/control_hz s
(control_hz divides the 500 Hz physics rate). The rotors follow the command with their first-order
lag. Observation (17,) float32: position minus
the target (3) m, velocity (3) m/s, attitude wxyz (4), body rates (3) rad/s, motor thrusts over
thrust_max (4), clipped to the space's bounds. Reward per step: -(|p - target| + 0.1 |v| + 0.01 |omega|), and -10 once when the
episode terminates early. Terminated on a contact (the ground), divergence, or more than `bound_m`
from the target; truncated after `duration_s`. `reset(seed=s)` starts hovering (rotors at hover
thrust) at the target plus a uniform offset of up to `start_offset_m` per axis, at a uniform yaw.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from swarm_mj.controllers.flight.rates import LoopRates
from swarm_mj.controllers.protocols import ROTOR_THRUSTS, Setpoints
from swarm_mj.model.airframe import airframe_named
from swarm_mj.model.compile import compile_model
from swarm_mj.envs.frames import FrameRenderer
from swarm_mj.envs.observe import LENGTH_M, RATE_RADPS, SPEED_MPS
from swarm_mj.loop.sim import Simulation
from swarm_mj.model.world import build_arena

EARLY_END_PENALTY = 10.0


class HeldThrusts:
    """A `swarm_mj.controllers.protocols.Controller` that outputs the rotor thrusts it was last given."""

    name = "rotor_control_env"
    output = ROTOR_THRUSTS

    def __init__(self, rate_hz: int, hover: float) -> None:
        self.rate_hz, self.hover = rate_hz, hover
        self.thrusts = np.full((1, 4), hover)

    def reset(self, vehicle, state) -> None:
        self.thrusts[:] = self.hover

    def compute(self, t, state, sp) -> np.ndarray:
        return self.thrusts


class RotorControlEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, control_hz: int = 100, target: tuple[float, float, float] = (0.0, 0.0, 2.0),
                 duration_s: float = 5.0, start_offset_m: float = 0.5, bound_m: float = 5.0,
                 render_mode: str | None = None, width: int = 640, height: int = 480, airframe: str = "x2") -> None:
        """airframe: a shipped airframe's name (x2, crazyflie2) or a parameter file (docs/airframes.md)."""
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode = {render_mode!r}: None or 'rgb_array'")
        rates = LoopRates(planner_hz=control_hz)  # one environment step = one "planner" tick of the loop
        self.target = np.asarray(target, float)
        self.duration_s, self.start_offset_m, self.bound_m = float(duration_s), float(start_offset_m), float(bound_m)
        self.render_mode = render_mode
        af = self.airframe = airframe_named(airframe)
        v = af.vehicle
        self.controller = HeldThrusts(control_hz, v.hover_thrust)
        model = compile_model(build_arena("rotor_control", self.target[None], 0.0, (), self.target + (1.0, 0.0, 0.0),
                                          af, actuators=False))
        self.sim = Simulation(model, 1, v, controller=self.controller, rates=rates, engine="numpy")
        self.command = Setpoints.zeros(1, overlays=False)
        self.command.pos_sp[:] = self.target
        self.thrust_max = float(v.thrust_max)
        self.hover_command = float(v.hover_thrust / v.thrust_max)
        self.action_space = spaces.Box(0.0, 1.0, (4,), np.float32)
        high = np.array([LENGTH_M] * 3 + [SPEED_MPS] * 3 + [1.0] * 4 + [RATE_RADPS] * 3 + [1.0] * 4, np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self._frames = FrameRenderer(width, height, "chase") if render_mode == "rgb_array" else None

    def _obs(self) -> np.ndarray:
        s = self.sim
        obs = np.concatenate([s.pos[0] - self.target, s.vel[0], s.quat[0], s.omega[0], s.act[0] / self.thrust_max])
        high = self.observation_space.high
        return np.clip(np.nan_to_num(obs, nan=0.0), -high, high).astype(np.float32)

    def _info(self) -> dict:
        return {"t": float(self.sim.data.time), "status": self.status or "flying",
                "distance_m": float(np.linalg.norm(self.sim.pos[0] - self.target))}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        start = self.target + rng.uniform(-self.start_offset_m, self.start_offset_m, 3)
        self.sim.reset(start[None], float(rng.uniform(-np.pi, np.pi)))
        self.sim.begin(self.duration_s)
        self.status: str | None = None
        return self._obs(), self._info()

    def step(self, action):
        self.controller.thrusts[0] = np.clip(np.asarray(action, float).reshape(4), 0.0, 1.0) * self.thrust_max
        self.status = self.sim.step(self.command)
        s = self.sim
        dist = float(np.linalg.norm(s.pos[0] - self.target))
        if self.status is None and dist > self.bound_m:
            self.status = "lost"
        reward = -(dist + 0.1 * float(np.linalg.norm(s.vel[0])) + 0.01 * float(np.linalg.norm(s.omega[0])))
        terminated = self.status in ("collision", "diverged", "lost")
        if terminated:
            reward -= EARLY_END_PENALTY
        if not np.isfinite(reward):  # a diverged state
            reward = -EARLY_END_PENALTY - self.bound_m
        return self._obs(), float(reward), terminated, self.status == "timeout", self._info()

    def render(self):
        if self._frames is None:
            return None
        return self._frames.render(self.sim.model, self.sim.data, self.target[None], self.target[None])

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()
