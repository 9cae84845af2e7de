"""Disturbances (swarm_mj.loop.dryden, swarm_mj.loop.disturbances, swarm_mj.loop.comms) against independent derivations."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import solve_discrete_lyapunov

from swarm_mj.loop import disturbances as D
from swarm_mj.loop.comms import CommsBoard
from swarm_mj.loop.dryden import filter_matrices, gust_series, low_altitude
from swarm_mj.errors import InputError
from swarm_mj.scenario import Scenario

V = 6.0


def mil_spectrum(omega, sigma, L, longitudinal):
    """MIL-F-8785C one-sided Dryden spectra, written out from the specification."""
    x = (L * omega / V) ** 2
    if longitudinal:
        return sigma ** 2 * 2 * L / (math.pi * V) / (1 + x)
    return sigma ** 2 * L / (math.pi * V) * (1 + 3 * x) / (1 + x) ** 2


def correlation(tau, sigma, L, longitudinal):
    """The spectra's autocorrelations (their Fourier transforms, derived by hand)."""
    r = V * tau / L
    return sigma ** 2 * math.exp(-r) * (1.0 if longitudinal else 1.0 - r / 2.0)


def test_low_altitude_intensities_and_scales():
    """At 10 ft: L_w = 10 ft, L_u = 10 / 0.18523^1.2 ft, sigma_w = 0.1 W20, sigma_u = sigma_w / 0.18523^0.4."""
    a = low_altitude("moderate", 1.0)  # below 10 ft: the handbook's 10 ft
    assert a.length[2] == pytest.approx(3.048)
    assert a.length[0] == pytest.approx(10 / 0.185230 ** 1.2 * 0.3048, rel=1e-6)
    assert a.sigma[2] == pytest.approx(0.1 * 30 * 0.514444, rel=1e-6)
    assert a.sigma[0] / a.sigma[2] == pytest.approx(1 / 0.185230 ** 0.4, rel=1e-6)


@pytest.mark.parametrize("axis", [0, 2])
def test_dryden_filter_variance_and_correlation_match_the_spectrum(axis):
    """The discrete filter at the physics step (2 ms), before any rescaling: its stationary variance is
    the integral of the MIL spectrum, and its autocorrelation at lags up to 3 L/V is the analytic one."""
    ax = low_altitude("severe", 2.0)
    sigma, L, lon = ax.sigma[axis], ax.length[axis], axis == 0
    var_spec = quad(lambda w: mil_spectrum(w, sigma, L, lon), 0, np.inf, limit=400)[0]
    assert var_spec == pytest.approx(sigma ** 2, rel=1e-6)
    dt = 0.002
    Ad, Qd, C = filter_matrices(sigma, L, V, dt, lon, exact_variance=False)
    P = solve_discrete_lyapunov(Ad, Qd)
    assert float(C @ P @ C) == pytest.approx(sigma ** 2, rel=1e-6)
    T = L / V
    for lag_s in (0.25 * T, T, 3 * T):
        k = int(round(lag_s / dt))
        r = float(C @ np.linalg.matrix_power(Ad, k) @ P @ C)
        assert r == pytest.approx(correlation(k * dt, sigma, L, lon), abs=1e-6 * sigma ** 2)


def test_dryden_series_sample_statistics_and_seeding():
    """A sampled series (4000 s at 0.05 s: the same exact filter) has the stated variance and lag-T
    correlation within sampling error, and a seed gives the same series (another seed another)."""
    ax = low_altitude("light", 2.0)
    g = gust_series("light", 2.0, V, 0.0, 0.05, 80000, np.random.default_rng(1))
    for a in (0, 2):
        s, T = ax.sigma[a], ax.length[a] / V
        assert g[:, a].std() == pytest.approx(s, rel=0.1)
        k = int(round(T / 0.05))
        rho = np.corrcoef(g[:-k, a], g[k:, a])[0, 1]
        assert rho == pytest.approx(correlation(k * 0.05, s, ax.length[a], a == 0) / s ** 2, abs=0.06)
    again = gust_series("light", 2.0, V, 0.0, 0.05, 80000, np.random.default_rng(1))
    other = gust_series("light", 2.0, V, 0.0, 0.05, 80000, np.random.default_rng(2))
    assert np.array_equal(again, g) and not np.allclose(other, g)


def test_mismatch_is_drawn_per_seed_deterministically_and_applied_to_the_model():
    spec = D.MismatchSpec((0.8, 1.2), (0.9, 1.1), (0.95, 1.05))
    a, b, c = D.draw_mismatch(spec, 5, 3), D.draw_mismatch(spec, 5, 3), D.draw_mismatch(spec, 5, 4)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.allclose(a["mass_scale"], c["mass_scale"])
    assert a["mass_scale"].min() >= 0.8 and a["mass_scale"].max() <= 1.2 and a["thrust_scale"].shape == (5, 4)
    from swarm_mj.run import runner

    nominal = runner.prepare("open_field", seed=3)
    sc = dataclasses.replace(nominal.scenario, mismatch=spec)
    p = runner.prepare(sc, seed=3)
    core = [b for b in range(p.model.nbody) if p.model.body(b).name == "uav2/core"][0]
    assert p.model.body_mass[core] == pytest.approx(nominal.model.body_mass[core] * a["mass_scale"][1], rel=1e-12)
    assert p.model.body_inertia[core] == pytest.approx(nominal.model.body_inertia[core] * a["inertia_scale"][1])
    assert np.allclose(p.sim.efficiency, a["thrust_scale"])
    assert p.sim.vehicle.mass == nominal.sim.vehicle.mass  # the controller keeps the nominal model
    assert p.disturbance_record["mismatch"]["mass_scale"] == np.round(a["mass_scale"], 4).tolist()


def test_comms_latency_delays_what_the_receiver_sees_by_the_stated_amount():
    """A ramp p(t) = t through a 0.1 s link at 50 Hz: every receiver holds p(t - 0.1) exactly; its own row is p(t)."""
    n, dt = 3, 0.02
    board = CommsBoard(D.CommsSpec(latency_s=0.1, loss=0.0), n, dt, seed=0)
    pos0 = np.zeros((n, 3))
    board.reset(pos0)
    for k in range(40):
        t = k * dt
        p = np.full((n, 3), t) + np.arange(n)[:, None]
        board.update(t, p, np.zeros((n, 3)))
        if k >= 5:
            seen = board.pos[0, 1, 0] - 1.0
            assert seen == pytest.approx(t - 0.1, abs=1e-12)
            assert board.pos[2, 2, 0] - 2.0 == pytest.approx(t)
    assert board.record()["message_age_mean_s"] > 0.09


def test_comms_loss_keeps_the_last_message_and_range_cuts_links():
    n, dt = 2, 0.02
    board = CommsBoard(D.CommsSpec(latency_s=0.0, loss=0.5, range_m=10.0), n, dt, seed=7)
    board.reset(np.zeros((n, 3)))
    ages = []
    for k in range(2000):
        t = k * dt
        p = np.array([[0.0, 0.0, 0.0], [5.0 if k < 1000 else 20.0, 0.0, 0.0]])
        board.update(t, p, np.zeros((n, 3)))
        ages.append(t - board.t_sent[0, 1])
    ages = np.array(ages)
    frac = (ages[:1000] < 1e-12).mean()
    assert 0.45 < frac < 0.55  # delivered about half the time; otherwise the previous message is kept
    assert set(np.round(ages[:1000] / dt).astype(int)) >= {0, 1, 2}
    assert ages[-1] > 19.0  # nothing arrived for 20 s
    assert board.pos[0, 1, 0] == 5.0  # out of range since t = 20 s: still the last message from 5 m


def test_scenario_tables_parse_and_bad_values_name_the_key():
    base = {"name": "t", "swarm": {"start": [0.0, 0.0, 2.0], "goal": [20.0, 0.0, 2.0]}}
    sc = Scenario.from_dict(base | {"environment": {"turbulence": "dryden", "turbulence_intensity": "severe"},
                                    "mismatch": {"mass_scale": [0.9, 1.1]},
                                    "comms": {"latency_s": 0.05, "loss": 0.1, "range_m": 20.0}})
    assert sc.turbulence.intensity == "severe" and sc.mismatch.mass_scale == (0.9, 1.1)
    assert sc.comms == D.CommsSpec(0.05, 0.1, 20.0)
    for bad, key in (({"environment": {"turbulence": "dryden", "turbulence_intensity": "gale"}},
                      "environment.turbulence_intensity"),
                     ({"mismatch": {"mass_scale": [1.2, 0.9]}}, "mismatch.mass_scale"),
                     ({"comms": {"loss": 1.0}}, "comms.loss"), ({"comms": {"delay": 1.0}}, "comms.delay")):
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            Scenario.from_dict(base | bad)


def test_turbulence_acts_in_both_engines_alike():
    """The gust hook of the compiled loop and of the NumPy loop: the same flight (to 1e-6 m), and a flight
    that differs from the calm one."""
    from swarm_mj.run import runner

    ends = {}
    for engine in ("compiled", "numpy"):
        p = runner.prepare("open_field", seed=0, duration_s=2.0, engine=engine, disturbance="severe")
        assert p.sim.gust.shape[0] >= 1000
        ends[engine] = runner.fly(p).log.pos[-1]
    calm = runner.fly(runner.prepare("open_field", seed=0, duration_s=2.0)).log.pos[-1]
    assert np.abs(ends["compiled"] - ends["numpy"]).max() < 1e-6
    assert np.abs(ends["compiled"] - calm).max() > 0.01
