"""The rotors without MuJoCo actuators: motor lag and thrust applied as one wrench per UAV body.

A MuJoCo `general` site actuator per rotor would compute a 3 x nv site Jacobian per rotor every
step (`mj_transmission`: rotors x nv = O(N^2) in the swarm size). The simulation's model has no
actuators instead (`build_world(..., actuators=False)`); each physics step the loop writes, for every
UAV, the resultant of its four rotors into `MjData.xfrc_applied` of the body that carries the thrust
sites (world frame, force and torque about the body's centre of mass), which MuJoCo maps to
generalized forces with one body Jacobian. The physics is the actuator model's, to rounding:

    T_i   = efficiency_i * act_i                      (gain 1; a motor fault scales it)
    force = R e_z sum_i T_i
    torque = sum_i (R r_i) x (R e_z T_i) + R e_z sum_i (-spin_i yaw_coeff) T_i
           = R (m_y, -m_x, sum_i yaw_i T_i),  m = sum_i T_i r_i   (body frame)

with R the body's orientation from the current qpos quaternion (normalised as MuJoCo's kinematics
does) and r_i the thrust site relative to the centre of mass. The motor lag is MuJoCo's
`dyntype="filter"` as `mj_step` integrates it (forward Euler, actearly off): the force uses the
activation at the start of the step, then act += dt * (clamp(ctrl, 0, thrust_max) - act) / tau.
tests/test_rotor_wrench.py checks both against the actuator model.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from swarm_mj.controllers.flight.vehicle import VehicleParams

THRUST_SITE = "thrust_"  # the rotor sites' name stem (swarm_mj.model.airframe): uav<i>/thrust_<rotor>


@dataclass
class RotorSet:
    """The rotors of n UAVs: where each UAV's wrench goes and the rotor geometry, (n, 4) per rotor."""

    body: np.ndarray  # (n,) int64: the body carrying UAV i's thrust sites
    arm: np.ndarray  # (n, 4, 3) m: thrust site relative to that body's centre of mass, body frame
    yaw: np.ndarray  # (n, 4) N m per N: -spin * yaw_coeff
    tau: float  # s, motor time constant
    thrust_max: float  # N, the command range is 0..thrust_max

    @classmethod
    def from_model(cls, model: mujoco.MjModel, n: int, vehicle: VehicleParams) -> "RotorSet":
        """UAV i (free joint i): its four thrust sites, in site order (the airframe's rotor order)."""
        body, arm = np.zeros(n, np.int64), np.zeros((n, 4, 3))
        for i in range(n):
            root = model.jnt_bodyid[i]
            sites = [s for s in range(model.nsite) if THRUST_SITE in model.site(s).name
                     and model.body_rootid[model.site_bodyid[s]] == model.body_rootid[root]]
            bodies = {int(model.site_bodyid[s]) for s in sites}
            if len(sites) != 4 or len(bodies) != 1:
                raise ValueError(f"UAV {i + 1}: expected 4 rotor sites named '*{THRUST_SITE}*' on one body, "
                                 f"found {len(sites)} on {len(bodies)} bodies")
            b = bodies.pop()
            if not _rigid_to_joint(model, b, root):
                raise ValueError(f"UAV {i + 1}: the rotor body must be the jointed body or fixed to it unrotated")
            body[i] = b
            arm[i] = model.site_pos[sites] - model.body_ipos[b]  # site quats are identity: thrust along body z
        yaw = np.broadcast_to(-vehicle.spin * vehicle.yaw_coeff, (n, 4)).copy()
        return cls(body, arm, yaw, float(vehicle.motor_tau), float(vehicle.thrust_max))


def _rigid_to_joint(model: mujoco.MjModel, b: int, root: int) -> bool:
    """Body b is `root` or a chain of joint-free children of it with identity orientation (R = R_qpos)."""
    while b != root:
        if model.body_jntnum[b] or not np.array_equal(model.body_quat[b], [1.0, 0.0, 0.0, 0.0]) or b == 0:
            return False
        b = model.body_parentid[b]
    return True


class RotorLoop:
    """The NumPy loop's rotors: (n, 4) command, motor state and efficiency, and the per-step update."""

    def __init__(self, rotors: RotorSet, xfrc: np.ndarray, quat: np.ndarray, dt: float) -> None:
        n = rotors.body.shape[0]
        self.rotors, self.xfrc, self.quat, self.dt = rotors, xfrc, quat, dt
        self.ctrl = np.zeros((n, 4))  # N, the controller's command
        self.act = np.zeros((n, 4))  # N, the motor state (MuJoCo's filter activation)
        self.efficiency = np.ones((n, 4))  # 1 healthy, < 1 after a motor fault
        self._thrust = np.zeros((n, 4))
        self._tb = np.zeros((n, 3))
        self._wrench = np.zeros((n, 6))
        self._dot = np.zeros((n, 4))

    def apply_wrench(self) -> None:
        """xfrc_applied of every UAV body from the current motor state and the current qpos attitude."""
        r = self.rotors
        t, tb, w = self._thrust, self._tb, self._wrench
        np.multiply(self.efficiency, self.act, out=t)
        rot = rotation(self.quat)
        m = np.einsum("ni,nic->nc", t, r.arm)
        tb[:, 0] = m[:, 1]
        tb[:, 1] = -m[:, 0]
        np.einsum("ni,ni->n", t, r.yaw, out=tb[:, 2])
        np.multiply(rot[:, :, 2], t.sum(axis=1)[:, None], out=w[:, 0:3])
        np.einsum("nij,nj->ni", rot, tb, out=w[:, 3:6])
        self.xfrc[r.body] = w

    def step(self) -> None:
        """Before one mj_step: the wrench from the motor state at the start of the step, then the motor
        state advanced over the step (MuJoCo's filter: act_dot from the clamped command, Euler)."""
        self.apply_wrench()
        dot = self._dot
        np.clip(self.ctrl, 0.0, self.rotors.thrust_max, out=dot)
        dot -= self.act
        dot /= self.rotors.tau
        dot *= self.dt
        self.act += dot


def rotation(quat: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of (n, 4) wxyz quaternions, normalised first (as MuJoCo's kinematics)."""
    q = quat / np.sqrt(np.einsum("ni,ni->n", quat, quat))[:, None]
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((q.shape[0], 3, 3))
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    r[:, 0, 0] = ww + xx - yy - zz
    r[:, 1, 1] = ww - xx + yy - zz
    r[:, 2, 2] = ww - xx - yy + zz
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    return r
