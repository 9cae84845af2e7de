"""Dryden turbulence (MIL-F-8785C, section 3.7; MIL-HDBK-1797, appendix A, low altitude) as gust velocities.

The continuous Dryden spectra (one-sided, circular frequency omega, true airspeed V, scale length L,
intensity sigma):

    Phi_u(omega) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)
    Phi_v(omega) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2   (w alike)

realised as white noise through the spectral factors H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
and H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2, T = L / V. Each filter is
discretised exactly at the physics step (zero-order hold of the state transition, the noise
covariance by Van Loan's matrix exponential), so the samples have the continuous process's
autocorrelation at every lag; tests/test_disturbances.py checks the variance and the correlation
functions R_u(tau) = sigma_u^2 exp(-V tau / L_u), R_v(tau) = sigma_v^2 (1 - V tau / (2 L_v)) exp(-V tau / L_v)
derived independently.

Low-altitude scales and intensities (h in ft, 10 <= h <= 1000; W20 the wind speed at 20 ft):
L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20,
sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4. W20: light 15 kn, moderate 30 kn, severe 45 kn.
A UAV below 10 ft uses h = 10 ft (the handbook's lower limit). The airspeed V is the mission's
cruise speed (the frozen-turbulence assumption with a fixed speed, as RotorPy's Dryden wind does).
u is along the steady wind's horizontal direction (the mission heading when there is none), v across
it, w up. The simulator adds the gust to MuJoCo's wind (`mjOption.wind`) at every physics step: one
field over the swarm, whose few metres are small beside L_u (23 m at 10 ft).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import expm, solve_discrete_lyapunov

FT = 0.3048  # m per ft
KNOT = 0.514444  # m/s per knot
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
INTENSITIES = tuple(W20_KNOTS)


@dataclass(frozen=True)
class DrydenAxes:
    """Intensities (m/s) and scale lengths (m) of the three gust components at one height."""

    sigma: tuple[float, float, float]  # u, v, w
    length: tuple[float, float, float]


def low_altitude(intensity: str, height_m: float) -> DrydenAxes:
    """MIL-F-8785C low-altitude sigma and L for `intensity` at `height_m` (clamped to 10..1000 ft)."""
    h = min(max(height_m / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * W20_KNOTS[intensity] * KNOT
    sigma_uv = sigma_w / k ** 0.4
    l_uv = h / k ** 1.2 * FT
    return DrydenAxes((sigma_uv, sigma_uv, sigma_w), (l_uv, l_uv, h * FT))


def filter_matrices(sigma: float, length: float, airspeed: float, dt: float, longitudinal: bool,
                    exact_variance: bool = True):
    """(Ad, Qd, C): the exact discrete state-space of the axis's spectral factor driven by white noise
    (x_k+1 = Ad x_k + w_k, w_k ~ N(0, Qd); gust = C x). exact_variance: Qd rescaled so that the
    stationary variance is sigma^2 to rounding (it is already, by construction; tests check the unscaled one)."""
    T = length / airspeed
    if longitudinal:
        A = np.array([[-1.0 / T]])
        B = np.array([[1.0]])
        C = np.array([sigma * math.sqrt(2.0 * length / (math.pi * airspeed)) / T])
    else:
        K = sigma * math.sqrt(length / (math.pi * airspeed))
        A = np.array([[0.0, 1.0], [-1.0 / T ** 2, -2.0 / T]])
        B = np.array([[0.0], [1.0]])
        C = np.array([K / T ** 2, K * math.sqrt(3.0) * T / T ** 2])
    n = A.shape[0]
    q = math.pi  # one-sided unit spectrum: E[n(t) n(s)] = pi delta(t - s)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = q * B @ B.T
    M[n:, n:] = A.T
    E = expm(M * dt)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    Qd = 0.5 * (Qd + Qd.T)
    if not exact_variance:
        return Ad, Qd, C
    P = solve_discrete_lyapunov(Ad, Qd)
    var = float(C @ P @ C)
    Qd *= sigma ** 2 / var  # exact already to rounding; this removes the rounding
    return Ad, Qd, C


def gust_series(intensity: str, height_m: float, airspeed: float, heading: float, dt: float, n_steps: int,
                rng: np.random.Generator) -> np.ndarray:
    """(n_steps, 3) m/s world-frame gust velocities at the physics step dt, started in the stationary state."""
    axes = low_altitude(intensity, height_m)
    body = np.zeros((n_steps, 3))
    for a in range(3):
        Ad, Qd, C = filter_matrices(axes.sigma[a], axes.length[a], airspeed, dt, longitudinal=a == 0)
        n = Ad.shape[0]
        Lq = np.linalg.cholesky(Qd + 1e-300 * np.eye(n)) if n > 1 else np.sqrt(Qd)
        P = solve_discrete_lyapunov(Ad, Qd)
        x = np.linalg.cholesky(P + 1e-300 * np.eye(n)) @ rng.standard_normal(n) if n > 1 else np.sqrt(P[0]) * rng.standard_normal(1)
        noise = rng.standard_normal((n_steps, n)) @ Lq.T
        _recurse(Ad, np.ascontiguousarray(C, dtype=float), x.astype(float), noise, body[:, a])
    c, s = math.cos(heading), math.sin(heading)
    world = np.empty_like(body)
    world[:, 0] = c * body[:, 0] - s * body[:, 1]
    world[:, 1] = s * body[:, 0] + c * body[:, 1]
    world[:, 2] = body[:, 2]
    return world


@njit(cache=True)
def _recurse(Ad, C, x, noise, out):
    """out[k] = C x_k, x_k+1 = Ad x_k + noise[k] (the filter at the physics rate)."""
    n = x.shape[0]
    y = np.empty(n)
    for k in range(out.shape[0]):
        acc = 0.0
        for i in range(n):
            acc += C[i] * x[i]
        out[k] = acc
        for i in range(n):
            s = noise[k, i]
            for j in range(n):
                s += Ad[i, j] * x[j]
            y[i] = s
        for i in range(n):
            x[i] = y[i]
