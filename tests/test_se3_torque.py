"""The SE(3) controller's torque under a simultaneous rotation about all three axes, against a value
derived here by hand (not from se3.py's code).

Every other controller test turns about one axis, where the gyroscopic term W x J W vanishes; a wrong
sign of that term survived them all. Here the body turns about x, y and z at once and is tilted about
all three axes, so every term of M = -k_R J e_R - k_W J W + W x J W is non-zero and each is written
out component by component for a diagonal J.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_mj.controllers.flight.se3 import SE3Controller, SE3Gains
from swarm_mj.controllers.protocols import Setpoints, StateEstimate
from swarm_mj.model.airframe import load_airframe

P0 = (0.0, 0.0, 2.0)


def _quat_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """wxyz of R = Rz(yaw) Ry(pitch) Rx(roll), by the half-angle products (independent of se3.py)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _torque(yaw: float, pitch: float, roll: float, w: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(controller's [Mx, My, Mz], hand-derived [Mx, My, Mz]) for a hovering vehicle at P0 with this
    attitude and body rate, asked to hold P0 with heading `yaw`."""
    vehicle = load_airframe().vehicle
    gains = SE3Gains(ki=(0.0, 0.0, 0.0))
    ctl = SE3Controller(gains)
    state = StateEstimate(np.array([P0]), np.zeros((1, 3)), _quat_zyx(yaw, pitch, roll)[None], np.array([w], float))
    ctl.reset(vehicle, state)
    sp = Setpoints.zeros(1, overlays=False)
    sp.pos_sp[:] = P0
    sp.yaw_sp[:] = yaw
    got = ctl.compute(0.0, state, sp)[0, 1:].copy()

    # by hand: zero position and velocity error, so the thrust vector is m g e3 and R_d = Rz(yaw);
    # R_d^T R = Ry(pitch) Rx(roll) = [[cp, sp sr, sp cr], [0, cr, -sr], [-sp, cp sr, cp cr]], and
    # e_R = vee(A - A^T) / 2 = (sr (1 + cp), sp (1 + cr), -sp sr) / 2
    cp, sp_, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    e_r = np.array([sr * (1 + cp), sp_ * (1 + cr), -sp_ * sr]) / 2
    jx, jy, jz = vehicle.inertia
    wx, wy, wz = w
    gyro = np.array([(jz - jy) * wy * wz, (jx - jz) * wz * wx, (jy - jx) * wx * wy])  # W x J W, J diagonal
    j = np.array([jx, jy, jz])
    want = -np.array(gains.kR) * j * e_r - np.array(gains.kW) * j * np.array(w) + gyro
    return got, want


@pytest.mark.parametrize("w", [(2.0, -3.0, 4.0), (-5.0, 1.5, -2.5)])
def test_torque_under_rotation_about_all_three_axes_is_the_hand_derived_one(w):
    got, want = _torque(0.0, 0.0, 0.0, w)  # level: the torque is the rate damping plus the gyroscopic term
    vehicle = load_airframe().vehicle
    jx, jy, jz = vehicle.inertia
    assert abs(jz - jy) * abs(w[1] * w[2]) > 0.1  # the gyroscopic term is large enough to matter here
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_torque_tilted_about_all_three_axes_and_turning_is_the_hand_derived_one():
    got, want = _torque(0.7, 0.2, -0.3, (1.0, -2.0, 3.0))
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
