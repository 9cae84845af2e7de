"""Quadrotor airframes: their parameters (`models/x2.toml`, `models/crazyflie2.toml`, or a file of
your own) and their MJCF model.

`load_airframe(path)` reads a parameter file; `airframe_named(model)` takes the scenario's
`[airframe] model` (a shipped model's name or a file's path). `shipped_airframes()` lists the names.

`build_quadrotor()` is a pure function returning a fresh `mjcf.RootElement`; call it once per UAV
(an MJCF model may be attached only once). Conventions, as MuJoCo Menagerie's:

- visual geoms: class "visual", group 2, no collisions;
- collision geoms: class "collision", group 3; a box for the body and a cylinder over each rotor
  disk, so "no contact" means no prop strike;
- an explicit `<inertial>` computed from the same geometry (body box + four rotor disks);
- four `general` actuators on rotor sites, thrust along the site's z axis with a yaw-torque gear term
  (-spin * yaw_coeff), first-order lag (`dyntype="filter"`), ctrl in newtons, 0..thrust_max
  (`actuators=False` leaves them out: the simulation applies the same forces itself, `swarm_mj.loop.rotors`);
- an `imu` site at the centre of mass with a gyro and an accelerometer.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarm_mj.controllers.flight.vehicle import VehicleParams
from swarm_mj.video.gl import import_mjcf
from swarm_mj.resources import data_dir

if TYPE_CHECKING:
    from dm_control import mjcf

MODELS_DIR = data_dir("models")  # the airframe files (package data when installed: swarm_mj.resources)
AIRFRAME_FILE = MODELS_DIR / "x2.toml"  # the default airframe, and the reference of the gain scaling


@dataclass(frozen=True)
class Airframe:
    """Everything the model builder needs, with the controller's view in `vehicle`."""

    vehicle: VehicleParams
    body_half_size: tuple[float, float, float]  # m
    body_mass: float  # kg
    rotor_mass: float  # kg, each
    rotor_z: float  # m, rotor plane height above the centre of mass
    body_z: float  # m, body box centre height relative to the centre of mass (negative: below)
    rotor_names: tuple[str, ...]
    disk_radius: float  # m
    disk_half_height: float  # m
    air_density: float  # kg/m^3
    air_viscosity: float  # Pa s
    name: str = "x2"
    cruise_speed_max_mps: float | None = None  # the planner's cruise speed is capped to this (None: no cap)
    climb_rate_mps: float = 2.0  # the planner's vertical speed limits ([flight]; absent: the X2's)
    descent_rate_mps: float = 1.5

    @property
    def radius(self) -> float:
        """Horizontal radius of the airframe's bounding circle (rotor tips), m."""
        return float(np.max(np.linalg.norm(self.vehicle.rotor_pos, axis=1)) + self.disk_radius)

    def inertia_about_com(self) -> tuple[float, float, float]:
        """Principal inertia of the geometry: a solid box body plus four thin rotor disks, kg m^2."""
        hx, hy, hz = self.body_half_size
        mb, mr, r = self.body_mass, self.rotor_mass, self.disk_radius
        box = mb / 3.0 * np.array([hy**2 + hz**2, hx**2 + hz**2, hx**2 + hy**2])
        box += mb * self.body_z**2 * np.array([1.0, 1.0, 0.0])  # parallel-axis shift of the box
        disk_own = mr * np.array([r**2 / 4.0, r**2 / 4.0, r**2 / 2.0])
        ixx = iyy = izz = 0.0
        for x, y in self.vehicle.rotor_pos:
            z = self.rotor_z
            ixx += mr * (y**2 + z**2)
            iyy += mr * (x**2 + z**2)
            izz += mr * (x**2 + y**2)
        total = box + 4 * disk_own + np.array([ixx, iyy, izz])
        return tuple(float(v) for v in total)  # type: ignore[return-value]


def shipped_airframes() -> tuple[str, ...]:
    """The names of the shipped airframes (models/*.toml), x2 first."""
    names = sorted(p.stem for p in MODELS_DIR.glob("*.toml"))
    return tuple(sorted(names, key=lambda n: n != "x2"))


def airframe_named(model: str = "x2") -> Airframe:
    """A shipped airframe by name (`x2`, `crazyflie2`) or a parameter file by path."""
    if model in shipped_airframes():
        return load_airframe(MODELS_DIR / f"{model}.toml")
    return load_airframe(Path(model))


@lru_cache(maxsize=8)
def load_airframe(path: Path = AIRFRAME_FILE) -> Airframe:
    """Read an airframe parameter file (TOML, units in the key names).

    [body] inertia_kg_m2 = [ixx, iyy, izz], when given, is the measured principal inertia; otherwise the
    inertia is computed from the geometry (body box + four rotor disks)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return _parse(tomllib.load(f), path)
    except (OSError, ValueError, KeyError, TypeError, IndexError, np.linalg.LinAlgError) as e:
        from swarm_mj.errors import InputError

        what = f"missing key {e.args[0]!r}" if isinstance(e, KeyError) else f"{type(e).__name__}: {e}"
        raise InputError(f"not a usable airframe parameter file ({what}; see models/x2.toml)", file=path) from None


def _positive(table: dict, key: str, default: float) -> float:
    value = float(table.get(key, default))
    if not value > 0.0:
        raise ValueError(f"[flight] {key} = {value:g}: must be > 0")
    return value


def _parse(p: dict, path: Path) -> Airframe:
    body, rotors, aero = p["body"], p["rotors"], p["aero"]
    flight = p.get("flight", {})
    pos = np.array(rotors["positions_m"], dtype=float)
    rotor_mass = float(body["rotor_mass_kg"])
    mass = float(body["mass_kg"]) + 4 * rotor_mass
    # The centre of mass: rotors sit above the body centre; shift everything so the CoM is the origin.
    rotor_z_raw = float(np.mean(pos[:, 2]))
    com_z = 4 * rotor_mass * rotor_z_raw / mass
    half = tuple(float(v) for v in body["half_size_m"])
    proto = Airframe(
        vehicle=VehicleParams(
            mass=mass,
            inertia=(1.0, 1.0, 1.0),
            rotor_pos=pos[:, :2].copy(),
            spin=np.array(rotors["spin"], dtype=float),
            yaw_coeff=float(rotors["yaw_coeff_m"]),
            thrust_max=float(rotors["thrust_max_n"]),
            motor_tau=float(rotors["motor_tau_s"]),
        ),
        body_half_size=half,  # type: ignore[arg-type]
        body_mass=float(body["mass_kg"]),
        rotor_mass=rotor_mass,
        rotor_z=rotor_z_raw - com_z,
        body_z=-com_z,
        rotor_names=tuple(rotors["names"]),
        disk_radius=float(rotors["disk_radius_m"]),
        disk_half_height=float(rotors["disk_half_height_m"]),
        air_density=float(aero["air_density_kg_m3"]),
        air_viscosity=float(aero["air_viscosity_pa_s"]),
        name=str(p.get("name", path.stem)),
        cruise_speed_max_mps=None if "cruise_speed_max_mps" not in flight else float(flight["cruise_speed_max_mps"]),
        climb_rate_mps=_positive(flight, "climb_rate_mps", 2.0),
        descent_rate_mps=_positive(flight, "descent_rate_mps", 1.5),
    )
    measured = body.get("inertia_kg_m2")
    inertia = tuple(float(v) for v in measured) if measured is not None else proto.inertia_about_com()
    vehicle = VehicleParams(
        mass=mass,
        inertia=inertia,
        rotor_pos=proto.vehicle.rotor_pos,
        spin=proto.vehicle.spin,
        yaw_coeff=proto.vehicle.yaw_coeff,
        thrust_max=proto.vehicle.thrust_max,
        motor_tau=proto.vehicle.motor_tau,
    )
    return Airframe(**{**proto.__dict__, "vehicle": vehicle})


def controller_for(airframe: Airframe, controller):
    """(controller, cascade gains) for `Simulation`: the gains derived from the airframe
    (`swarm_mj.controllers.flight.gains`, the X2 the reference), and "se3" as an SE3Controller with its derived gains."""
    gains = derived_gains(airframe.vehicle)
    if isinstance(controller, str) and controller == "se3":
        controller = derived_se3(airframe.vehicle)
    return controller, gains


def derived_gains(vehicle: VehicleParams):
    """The cascade's gains for `vehicle`, scaled from the X2's design (`swarm_mj.controllers.flight.gains`)."""
    from swarm_mj.controllers.flight.gains import cascade_gains

    return cascade_gains(vehicle, load_airframe(AIRFRAME_FILE).vehicle)


def derived_se3(vehicle: VehicleParams):
    """An SE3Controller with its gains for `vehicle`, scaled from the X2's design."""
    from swarm_mj.controllers.flight.gains import se3_gains
    from swarm_mj.controllers.flight.se3 import SE3Controller

    return SE3Controller(se3_gains(vehicle, load_airframe(AIRFRAME_FILE).vehicle))


def build_quadrotor(name: str, airframe: Airframe, rgba: tuple[float, float, float, float],
                    actuators: bool = True) -> mjcf.RootElement:
    """A fresh MJCF model of one quadrotor named `name`; its origin is the centre of mass.
    actuators=False: no rotor actuators (the thrust sites stay), for the simulation's own rotor wrench."""
    v = airframe.vehicle
    mjcf = import_mjcf()  # dm_control.mjcf without its GL renderer: no EGL needed
    model = mjcf.RootElement(model=name)
    visual = model.default.add("default", dclass="visual")
    visual.geom.set_attributes(group=2, contype=0, conaffinity=0, mass=0, density=0)
    collision = model.default.add("default", dclass="collision")
    collision.geom.set_attributes(group=3, contype=1, conaffinity=1, mass=0, density=0, rgba=(0.5, 0.5, 0.5, 0.3))

    body = model.worldbody.add("body", name="core")
    body.add("inertial", pos=(0, 0, 0), mass=v.mass, diaginertia=v.inertia)
    body_z = airframe.body_z
    vs = airframe.disk_radius / 0.13  # visual detail (arms, hubs) drawn to the X2's proportions
    hx, hy, hz = airframe.body_half_size
    body.add("geom", name="body", dclass="collision", type="box", size=(hx, hy, hz), pos=(0, 0, body_z))
    body.add("geom", name="shell", dclass="visual", type="ellipsoid", size=(hx * 1.1, hy * 1.3, hz * 1.2),
             rgba=rgba, pos=(0, 0, body_z))
    for (x, y), rname in zip(v.rotor_pos, airframe.rotor_names):
        z = airframe.rotor_z
        arm_len = float(np.hypot(x, y))
        body.add("geom", name=f"arm_{rname}", dclass="visual", type="capsule", size=(0.012 * vs,),
                 fromto=(0, 0, body_z, x * (1 - 0.02 * vs / arm_len), y * (1 - 0.02 * vs / arm_len), z),
                 rgba=(0.15, 0.15, 0.15, 1))
        body.add("geom", name=f"rotor_{rname}", dclass="collision", type="cylinder",
                 size=(airframe.disk_radius, airframe.disk_half_height), pos=(x, y, z))
        body.add("geom", name=f"disk_{rname}", dclass="visual", type="cylinder",
                 size=(airframe.disk_radius, 0.004 * vs), pos=(x, y, z), rgba=(*rgba[:3], 0.35))
        body.add("geom", name=f"hub_{rname}", dclass="visual", type="cylinder", size=(0.018 * vs, 0.015 * vs),
                 pos=(x, y, z - 0.01 * vs), rgba=(0.1, 0.1, 0.1, 1))
        body.add("site", name=f"thrust_{rname}", pos=(x, y, z), size=(0.01 * vs,), group=5)
    body.add("site", name="imu", pos=(0, 0, 0), size=(0.01 * vs,), group=5)

    for rname, s in zip(airframe.rotor_names, v.spin if actuators else ()):
        model.actuator.add(
            "general", name=f"motor_{rname}", site=f"thrust_{rname}",
            gear=(0, 0, 1, 0, 0, -s * v.yaw_coeff),
            dyntype="filter", dynprm=(v.motor_tau,), gainprm=(1,), biastype="none",
            ctrllimited=True, ctrlrange=(0, v.thrust_max),
        )
    model.sensor.add("gyro", name="gyro", site="imu")
    model.sensor.add("accelerometer", name="accel", site="imu")
    return model
