"""Disturbances of a run: Dryden turbulence, model mismatch and imperfect comms (docs/baselines.md).

Scenario tables (validated by `parse`, called from swarm_mj.scenario):

    [environment]
    turbulence = "dryden"                 # "none" (default) or "dryden" (swarm_mj.loop.dryden), beside wind_mps
    turbulence_intensity = "moderate"     # "light" | "moderate" | "severe"

    [mismatch]                            # per-UAV true-model scales, uniform per seed; the controller keeps the nominal model
    mass_scale = [0.9, 1.1]
    inertia_scale = [0.9, 1.1]
    thrust_scale = [0.95, 1.05]           # per rotor: its thrust per commanded thrust

    [comms]                               # every link of the information topology (swarm_mj.loop.comms)
    latency_s = 0.06
    loss = 0.1                            # drop probability per message; the receiver keeps the last one
    range_m = 30.0                        # a link longer than this is lost

`LEVELS` names four disturbance levels (`--disturbance`, `swarm-mj sweep --disturbances`) that set
all three tables at once. Every draw is seeded from the run's seed, in its own stream
(SeedSequence([seed, 21, k]): turbulence k = 1, mismatch 2, comms 3), and recorded in metrics.json.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class TurbulenceSpec:
    intensity: str  # "light" | "moderate" | "severe"


@dataclass(frozen=True)
class MismatchSpec:
    mass_scale: tuple[float, float] = (1.0, 1.0)
    inertia_scale: tuple[float, float] = (1.0, 1.0)
    thrust_scale: tuple[float, float] = (1.0, 1.0)


@dataclass(frozen=True)
class CommsSpec:
    latency_s: float = 0.0
    loss: float = 0.0
    range_m: float = math.inf


LEVELS: dict[str, dict] = {  # --disturbance: each level's tables (docs/baselines.md)
    "none": {},
    "light": {"turbulence": TurbulenceSpec("light"),
              "mismatch": MismatchSpec((0.95, 1.05), (0.95, 1.05), (0.98, 1.02)),
              "comms": CommsSpec(0.02, 0.05, 40.0)},
    "moderate": {"turbulence": TurbulenceSpec("moderate"),
                 "mismatch": MismatchSpec((0.9, 1.1), (0.9, 1.1), (0.95, 1.05)),
                 "comms": CommsSpec(0.06, 0.15, 25.0)},
    "severe": {"turbulence": TurbulenceSpec("severe"),
               "mismatch": MismatchSpec((0.8, 1.2), (0.8, 1.2), (0.9, 1.1)),
               "comms": CommsSpec(0.16, 0.3, 15.0)},
}
LEVEL_NAMES = tuple(LEVELS)
STREAM_TURBULENCE, STREAM_MISMATCH, STREAM_COMMS = 1, 2, 3


def rng_for(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), 21, stream]))


def at_level(scenario, level: str | None):
    """The scenario with a disturbance level's tables in place of its own (None: unchanged)."""
    if level is None:
        return scenario
    if level not in LEVELS:
        from swarm_mj.errors import InputError

        raise InputError(f"--disturbance must be one of {', '.join(LEVEL_NAMES)}, got {level!r}")
    return replace(scenario, **({"turbulence": None, "mismatch": None, "comms": None} | LEVELS[level]))


# ---------------------------------------------------------------------------------------------
# Parsing (the scenario parser `p` supplies number/choice/vector and fail)
def parse(p, data: dict, env: dict) -> dict:
    """The Scenario fields of [environment] turbulence keys, [mismatch] and [comms]."""
    out: dict = {"turbulence": None, "mismatch": None, "comms": None}
    kind = p.choice(env.get("turbulence", "none"), "environment.turbulence", ("none", "dryden"))
    if kind == "dryden":
        from swarm_mj.loop.dryden import INTENSITIES  # SciPy and numba: only when a scenario asks for turbulence

        out["turbulence"] = TurbulenceSpec(p.choice(env.get("turbulence_intensity", "light"),
                                                    "environment.turbulence_intensity", INTENSITIES))
    elif "turbulence_intensity" in env:
        raise p.fail("environment.turbulence_intensity", "is set but turbulence is not \"dryden\" "
                     "(add turbulence = \"dryden\" or remove turbulence_intensity)")
    if "mismatch" in data:
        t = p.table(data["mismatch"], "mismatch")
        keys = ("mass_scale", "inertia_scale", "thrust_scale")
        p.check_keys(t, "mismatch", keys, "[mismatch]")
        ranges = {}
        for k in keys:
            lo, hi = p.vector(t.get(k, [1.0, 1.0]), f"mismatch.{k}", 2, positive=True)
            if lo > hi or not (0.5 <= lo and hi <= 2.0):
                raise p.fail(f"mismatch.{k}", f"expected [min, max] with 0.5 <= min <= max <= 2.0, got {[lo, hi]}")
            ranges[k] = (lo, hi)
        out["mismatch"] = MismatchSpec(**ranges)
    if "comms" in data:
        t = p.table(data["comms"], "comms")
        p.check_keys(t, "comms", ("latency_s", "loss", "range_m"), "[comms]")
        lat = p.number(t.get("latency_s", 0.0), "comms.latency_s", nonneg=True)
        loss = p.number(t.get("loss", 0.0), "comms.loss", nonneg=True)
        rng_m = p.number(t.get("range_m", 1e9), "comms.range_m", positive=True)
        if lat > 2.0:
            raise p.fail("comms.latency_s", f"{lat:g} s is beyond the accepted 0..2 s")
        if loss >= 1.0:
            raise p.fail("comms.loss", f"{loss:g} must be below 1 (a drop probability; 1 would never deliver)")
        out["comms"] = CommsSpec(lat, loss, rng_m)
    return out


# ---------------------------------------------------------------------------------------------
# Applying them to a prepared run
def draw_mismatch(spec: MismatchSpec, n: int, seed: int) -> dict[str, np.ndarray]:
    """Per-UAV mass and inertia scales (n,), per-rotor thrust scales (n, 4), uniform in the ranges."""
    rng = rng_for(seed, STREAM_MISMATCH)
    return {"mass_scale": rng.uniform(*spec.mass_scale, size=n),
            "inertia_scale": rng.uniform(*spec.inertia_scale, size=n),
            "thrust_scale": rng.uniform(*spec.thrust_scale, size=(n, 4))}


def apply_mismatch(model, sim, draws: dict[str, np.ndarray]) -> None:
    """Scale the compiled model's UAV body masses and inertias, and the rotors' thrust per command.
    The controller keeps the nominal `VehicleParams`. MuJoCo's derived constants are recomputed
    (mj_setConst: without it the stale subtree masses made the flight diverge); reset the simulation after."""
    import mujoco

    root = model.body_rootid
    for i in range(sim.n):
        uav_root = root[model.jnt_bodyid[i]]
        bodies = np.flatnonzero(root == uav_root)
        model.body_mass[bodies] *= draws["mass_scale"][i]
        model.body_inertia[bodies] *= draws["inertia_scale"][i]
    mujoco.mj_setConst(model, sim.data)
    sim.set_thrust_scale(draws["thrust_scale"])


def prepare_disturbances(prep) -> dict:
    """Apply the prepared run's scenario disturbances (turbulence, mismatch); the record for metrics.json.
    Comms are a planner wrapper (swarm_mj.loop.comms), applied by swarm_mj.campaign.baselines."""
    sc, sim, seed = prep.scenario, prep.sim, prep.seed
    rec: dict = {}
    turb = getattr(sc, "turbulence", None)
    if turb is not None:
        from swarm_mj.loop.dryden import gust_series, low_altitude

        height = float(sc.swarm.start[2])
        w = np.asarray(sc.wind_mps, float)
        heading = math.atan2(w[1], w[0]) if math.hypot(w[0], w[1]) > 1e-9 else sc.swarm.heading
        n_steps = int(round(prep.duration_s * sim.rates.physics_hz)) + 2
        gust = gust_series(turb.intensity, height, sc.swarm.cruise_speed_mps, heading, sim.rates.physics_dt,
                           n_steps, rng_for(seed, STREAM_TURBULENCE))
        sim.set_gusts(gust)
        axes = low_altitude(turb.intensity, height)
        rec["turbulence"] = {"model": "dryden", "intensity": turb.intensity,
                             "sigma_uvw_mps": [round(s, 3) for s in axes.sigma],
                             "length_uvw_m": [round(v, 2) for v in axes.length],
                             "airspeed_mps": sc.swarm.cruise_speed_mps,
                             "gust_rms_uvw_mps": [round(float(v), 3) for v in np.sqrt((gust ** 2).mean(axis=0))]}
    mis = getattr(sc, "mismatch", None)
    if mis is not None:
        draws = draw_mismatch(mis, sim.n, seed)
        apply_mismatch(prep.model, sim, draws)
        sim.reset(prep.layout.start_positions, prep.layout.heading)
        rec["mismatch"] = {k: np.round(v, 4).tolist() for k, v in draws.items()}
    return rec
