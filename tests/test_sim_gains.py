"""`Simulation` built directly (not through `prepare`) flies the gains derived from the vehicle it is given."""

from dataclasses import replace

import numpy as np

from swarm_mj.controllers.flight.cascade import ControllerGains
from swarm_mj.controllers.flight.se3 import SE3Gains
from swarm_mj import flight_tests as ft
from swarm_mj.model.airframe import airframe_named
from swarm_mj.loop.arena import arena_simulation
from swarm_mj.model.compile import compile_model
from swarm_mj.loop.sim import Simulation
from swarm_mj.model.world import build_arena

X2, CF = airframe_named("x2"), airframe_named("crazyflie2")


def _sim(frame, controller, gains=None):
    start = np.array([[0.0, 0.0, 2.0]])
    model = compile_model(build_arena("g", start, 0.0, (), start[0] + (10, 0, 0), frame, actuators=False))
    return Simulation(model, 1, frame.vehicle, gains, controller=controller, engine="numpy")


def test_the_x2_defaults_are_the_reference_design():
    assert _sim(X2, "cascade").controller.gains == ControllerGains()
    assert _sim(X2, "se3").controller.gains == SE3Gains()


def test_a_crazyflie_vehicle_gets_its_own_gains_for_both_built_ins():
    cascade, se3 = _sim(CF, "cascade").controller.gains, _sim(CF, "se3").controller.gains
    # the Crazyflie's inner loops are faster than the X2's (time-scale similarity): larger attitude gains
    assert np.all(np.asarray(cascade.attitude.kp) > np.asarray(ControllerGains().attitude.kp))
    assert np.all(np.asarray(se3.kR) > np.asarray(SE3Gains().kR))
    given = replace(ControllerGains(), position=replace(ControllerGains().position, kp=(1.0, 1.0, 1.0)))
    assert _sim(CF, "cascade", given).controller.gains is given  # gains passed are flown as given


def test_a_directly_built_crazyflie_se3_hovers_still():
    h = ft.hover(arena_simulation([ft.P0], controller="se3", airframe=CF, engine="numpy"))
    assert h["contacts"] == 0 and h["drift_max_m"] < 0.01 and h["tilt_max_deg"] < 0.5, h
