"""Controller gains derived from the airframe: a dynamically similar design of the reference airframe's.

The gain dataclasses' defaults (`ControllerGains`, `SE3Gains`) are the design for the reference
airframe, the X2 class of `models/x2.toml`. For another airframe each loop is made faster or slower
by a time-scale factor alpha, and every gain with units s^-k is multiplied by alpha^k (a P gain in
1/s by alpha, an I gain in 1/s^2 by alpha^2, a dimensionless D gain not at all), which keeps each
loop's damping and the separation between loops:

- inner loops (body rate, attitude; se3's kR, kW), per body axis:
  alpha_in = min(tau_ref / tau, sqrt(A / A_ref)), tau the motor time constant (the lag that bounds
  the inner bandwidth) and A the angular acceleration the rotors can give about the axis from hover
  (each rotor moving by min(hover, thrust_max - hover) thrust): a loop alpha times faster asks
  alpha^2 times the angular acceleration;
- outer loops (position and velocity; se3's kx, kv, ki), the same factor on every world axis:
  alpha_out = min(alpha_in (roll/pitch), 1): the outer loop is slowed with a slower inner loop, and
  not sped up with a faster one, because what bounds it, the horizontal acceleration the tilt limit
  allows (g tan(tilt_max)), is the same for every airframe at the same tilt limit. (The vertical authority,
  thrust_frac_max 4 thrust_max - m g, bounds only large commands, which the thrust limit and the
  anti-windup handle; scaling z by it too, as first tried, left the Crazyflie's z integrator so slow
  that se3 still crept 3.3 cm toward its hover point 4 s after a 0.4 m offset, against 3.7 mm unscaled.)

Limits that are speeds, angles or fractions (v_corr_max, v_max, tilt_max, thrust fractions, i_zone)
and the integrators' clamps in acceleration units (disturbance budgets) are not time scales: they
stay. For the reference airframe every alpha is exactly 1.0 and the gains are the defaults, bit for
bit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .attitude import AttitudeGains
from .cascade import ControllerGains
from .position import PositionGains
from .rate import RateGains
from .se3 import SE3Gains
from .vehicle import GRAVITY, VehicleParams


@dataclass(frozen=True)
class TimeScales:
    """alpha per body axis (roll, pitch, yaw) for the inner loops, per world axis (x, y, z) for the outer."""

    inner: tuple[float, float, float]
    outer: tuple[float, float, float]


def angular_authority(v: VehicleParams) -> np.ndarray:
    """(3,) rad/s^2: the angular acceleration about body x, y, z the rotors give from hover."""
    d = min(v.hover_thrust, v.thrust_max - v.hover_thrust)  # N each rotor can move either way
    torque = np.abs(v.allocation[1:4]).sum(axis=1) * d  # |dMx|, |dMy|, |dMz| with every rotor helping
    return torque / np.array(v.inertia)


def lift_margin(v: VehicleParams, thrust_frac_max: float) -> float:
    """m/s^2: the upward acceleration the thrust headroom leaves at full thrust (<= 0: cannot climb)."""
    return (thrust_frac_max * 4.0 * v.thrust_max / v.weight - 1.0) * GRAVITY


def time_scales(v: VehicleParams, ref: VehicleParams, thrust_frac_max: float = 0.9) -> TimeScales:
    """The factors alpha of `v` against the reference airframe `ref` (module docstring)."""
    if v.motor_tau <= 0.0:
        raise ValueError(f"motor_tau = {v.motor_tau} s: the gain scaling needs a motor lag > 0")
    lag = ref.motor_tau / v.motor_tau
    inner = np.minimum(lag, np.sqrt(angular_authority(v) / angular_authority(ref)))
    if lift_margin(v, thrust_frac_max) <= 0.0:
        raise ValueError("the rotors cannot lift this airframe with the thrust headroom the controller keeps "
                         f"({thrust_frac_max:g} x 4 x {v.thrust_max:g} N < m g = {v.weight:.4g} N)")
    outer = min(float(inner[0]), 1.0)
    return TimeScales(tuple(float(a) for a in inner), (outer, outer, outer))  # type: ignore[arg-type]


def _scaled(gains: tuple[float, ...], alpha: tuple[float, ...], power: int) -> tuple[float, ...]:
    return tuple(g * a**power for g, a in zip(gains, alpha))


def cascade_gains(v: VehicleParams, ref: VehicleParams, base: ControllerGains = ControllerGains()) -> ControllerGains:
    """The cascade's gains for airframe `v`: `base` (the reference design) scaled by `time_scales`."""
    pg, ag, rg = base.position, base.attitude, base.rate
    s = time_scales(v, ref, pg.thrust_frac_max)
    position: PositionGains = replace(pg, kp=_scaled(pg.kp, s.outer, 1), kv=_scaled(pg.kv, s.outer, 1),
                                      ki=_scaled(pg.ki, s.outer, 2))
    attitude: AttitudeGains = replace(ag, kp=_scaled(ag.kp, s.inner, 1), rate_max=_scaled(ag.rate_max, s.inner, 1))
    rate: RateGains = replace(rg, kp=_scaled(rg.kp, s.inner, 1), ki=_scaled(rg.ki, s.inner, 2),
                              i_max=rg.i_max * s.inner[0] ** 2)  # kd is dimensionless: it stays
    return ControllerGains(position=position, attitude=attitude, rate=rate)


def se3_gains(v: VehicleParams, ref: VehicleParams, base: SE3Gains = SE3Gains()) -> SE3Gains:
    """The SE(3) controller's gains for airframe `v`: `base` scaled by `time_scales`."""
    s = time_scales(v, ref, base.thrust_frac_max)
    return replace(base, kx=_scaled(base.kx, s.outer, 2), kv=_scaled(base.kv, s.outer, 1),
                   ki=_scaled(base.ki, s.outer, 3), kR=_scaled(base.kR, s.inner, 2), kW=_scaled(base.kW, s.inner, 1))
