"""Fly your own flight controller: a small-angle PD controller, beside the built-in cascade and se3.

    python examples/custom_controller.py [--scenario open_field] [--duration 40] [--out runs/pd]

A controller is any object with `rate_hz`, `output`, reset(vehicle, state) and
compute(t, state, setpoints) -> (n, 4) (docs/api.md). This one runs at 250 Hz and outputs collective
thrust and body torques, which the simulator's mixer allocates to the four rotors.
"""

from __future__ import annotations

import argparse

import numpy as np

import swarm_mj

G = 9.81  # m/s^2


class SmallAnglePD:
    """Acceleration from PD on position -> roll/pitch angles (small-angle, yaw-rotated) -> PD on angles."""

    name = "small_angle_pd"
    rate_hz = 250  # must divide the physics rate, 500 Hz
    output = swarm_mj.THRUST_TORQUES  # (n, 4): collective thrust N, body torques N m

    def __init__(self, kp: float = 4.0, kd: float = 3.5, k_att: float = 120.0, k_rate: float = 18.0,
                 k_yaw: float = 8.0, k_yaw_rate: float = 5.0, tilt_max_deg: float = 30.0) -> None:
        self.kp, self.kd = kp, kd  # 1/s^2, 1/s: position loop
        self.k_att, self.k_rate = k_att, k_rate  # 1/s^2, 1/s: roll and pitch
        self.k_yaw, self.k_yaw_rate = k_yaw, k_yaw_rate  # 1/s^2, 1/s: yaw
        self.tilt_max = np.radians(tilt_max_deg)

    def reset(self, vehicle, state) -> None:
        self.mass = vehicle.mass
        self.inertia = np.array(vehicle.inertia)  # kg m^2, body x, y, z
        self.out = np.zeros((state.n, 4))

    def compute(self, t, state, sp) -> np.ndarray:
        q = state.quat
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

        acc = self.kp * (sp.pos_sp - state.pos) + self.kd * (sp.vel_sp - state.vel) + sp.acc_sp
        c, s = np.cos(yaw), np.sin(yaw)
        ax_body = c * acc[:, 0] + s * acc[:, 1]  # the horizontal demand in the heading frame
        ay_body = -s * acc[:, 0] + c * acc[:, 1]
        pitch_sp = np.clip(ax_body / G, -self.tilt_max, self.tilt_max)
        roll_sp = np.clip(-ay_body / G, -self.tilt_max, self.tilt_max)
        yaw_err = (sp.yaw_sp - yaw + np.pi) % (2 * np.pi) - np.pi

        thrust = self.mass * (G + acc[:, 2]) / (np.cos(roll) * np.cos(pitch))
        ang_acc = np.stack([self.k_att * (roll_sp - roll) - self.k_rate * state.omega[:, 0],
                            self.k_att * (pitch_sp - pitch) - self.k_rate * state.omega[:, 1],
                            self.k_yaw * yaw_err - self.k_yaw_rate * state.omega[:, 2]], axis=1)
        self.out[:, 0] = np.maximum(thrust, 0.0)
        self.out[:, 1:] = ang_acc * self.inertia
        return self.out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="open_field")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--out", help="write the run folder here (plots and a video)")
    args = ap.parse_args()

    run = swarm_mj.fly(args.scenario, planner="improved", controller=SmallAnglePD(), seed=0, duration_s=args.duration)
    m = run.metrics
    print(f"{m['scenario']} flown by {m['controller']}: {run.status} ({m['end_reason']}), contacts {m['contacts']}, "
          f"tracking RMS {m['tracking_error_rms_m']} m, max {m['tracking_error_max_m']} m")
    if args.out:
        print("wrote", run.write(args.out, video=True, size=(480, 360)))


if __name__ == "__main__":
    main()
