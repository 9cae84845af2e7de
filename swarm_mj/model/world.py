"""World generation: one resolved scenario (`Layout`) in, one `mjcf.RootElement` out.

The world holds a ground plane, lights, an `overview` and a `chase` camera, the UAVs `uav1`..`uavN`
(each a freshly built quadrotor attached with a free joint, hovering at its start slot) and the
obstacles, named as in the layout (`obstacle_00`, ...). Obstacles are static geoms of the world
body, so they never collide with each other or the ground: every contact involves a UAV.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from swarm_mj.controllers.flight.rates import RATES
from swarm_mj.model.airframe import Airframe, build_quadrotor, load_airframe
from swarm_mj.model.palette import UAV_COLORS
from swarm_mj.scenario import Layout, ObstacleSpec
from swarm_mj.shapes import shape_of
from swarm_mj.video.gl import import_mjcf

if TYPE_CHECKING:
    from dm_control import mjcf

TIMESTEP_S = RATES.physics_dt  # physics step (2 ms at 500 Hz), from the one source of loop rates
OBSTACLE_RGBA = (0.55, 0.50, 0.45, 1.0)


def uav_rgba(i: int) -> tuple[float, float, float, float]:
    """Colour of UAV i (0-based), RGBA: the palette's (swarm_mj.model.palette)."""
    r, g, b = UAV_COLORS[i % len(UAV_COLORS)]
    return float(r), float(g), float(b), 1.0


def build_world(layout: Layout, airframe: Airframe | None = None, actuators: bool = True) -> mjcf.RootElement:
    """The MJCF model of one scenario at one seed. actuators=False: the rotors without MuJoCo actuators,
    as the simulation flies it (`swarm_mj.loop.rotors` applies their forces); True: a self-contained world."""
    sc = layout.scenario
    return build_arena(sc.name, layout.start_positions, layout.heading, layout.obstacles,
                       np.asarray(sc.swarm.goal, float), airframe, wind=sc.wind_mps, actuators=actuators)


def build_arena(name: str, start_positions: np.ndarray, heading: float,
                obstacles: tuple[ObstacleSpec, ...], goal: np.ndarray,
                airframe: Airframe | None = None, wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
                actuators: bool = True) -> mjcf.RootElement:
    """The world from its parts: UAV start positions (n, 3) m, heading (rad), obstacle specs, goal (3,) m,
    steady wind (3,) m/s (it acts through the bodies' drag)."""
    airframe = airframe or load_airframe()
    start_positions = np.atleast_2d(np.asarray(start_positions, float))
    mjcf = import_mjcf()  # dm_control.mjcf without its GL renderer: no EGL needed
    world = mjcf.RootElement(model=name)
    world.compiler.set_attributes(angle="radian", autolimits=True)
    world.option.set_attributes(
        timestep=TIMESTEP_S,
        gravity=(0, 0, -9.81),
        density=airframe.air_density,
        viscosity=airframe.air_viscosity,
        integrator="implicitfast",
        wind=tuple(float(w) for w in wind),
    )
    world.size.set_attributes(memory="8M")
    vis = world.visual
    vis.headlight.set_attributes(ambient=(0.35, 0.35, 0.35), diffuse=(0.5, 0.5, 0.5), specular=(0.1, 0.1, 0.1))
    vis.map.set_attributes(znear=0.01, zfar=500)
    vis.quality.set_attributes(shadowsize=2048)
    getattr(vis, "global").set_attributes(offwidth=1920, offheight=1080)

    world.asset.add("texture", name="grid", type="2d", builtin="checker", width=512, height=512,
                    rgb1=(0.32, 0.36, 0.30), rgb2=(0.27, 0.31, 0.26), mark="edge", markrgb=(0.4, 0.44, 0.38))
    world.asset.add("material", name="ground", texture="grid", texrepeat=(1, 1), texuniform=True, reflectance=0.0)
    world.asset.add("texture", name="sky", type="skybox", builtin="gradient", rgb1=(0.55, 0.7, 0.9),
                    rgb2=(0.95, 0.97, 1.0), width=256, height=256)

    start = start_positions[0]
    extent = _map_extent(start_positions, goal, obstacles)
    half = max(extent[2] - extent[0], extent[3] - extent[1]) / 2 + 20.0
    centre = ((extent[0] + extent[2]) / 2, (extent[1] + extent[3]) / 2)
    world.worldbody.add("geom", name="ground", type="plane", size=(half, half, 0.1),
                        pos=(centre[0], centre[1], 0), material="ground", contype=1, conaffinity=1)
    world.worldbody.add("light", name="sun", pos=(centre[0], centre[1], 60), dir=(0.3, 0.2, -1),
                        directional=True, diffuse=(0.7, 0.7, 0.7), castshadow=True)

    # Overview: above and behind the start, looking down the start-goal line.
    mid = (start + goal) / 2
    span = float(np.linalg.norm(goal - start))
    back = np.array([math.cos(heading), math.sin(heading), 0.0])
    cam_pos = mid - back * span * 0.9 + np.array([0, 0, span * 0.7])
    world.worldbody.add("camera", name="overview", mode="targetbody", target="overview_target", pos=cam_pos, fovy=50)
    world.worldbody.add("body", name="overview_target", pos=mid)

    for spec in obstacles:  # each shape's own geom (swarm_mj.shapes)
        shape_of(spec).add_geom(world.worldbody, spec, OBSTACLE_RGBA)

    for i, p in enumerate(start_positions):
        uav = build_quadrotor(f"uav{i + 1}", airframe, uav_rgba(i), actuators)
        if i == 0:  # chase camera: behind and above the leader, following its centre of mass
            uav.find("body", "core").add("camera", name="chase", mode="trackcom", pos=(-6.0, 0.0, 3.0),
                                         xyaxes=(0, -1, 0, 0.45, 0, 1), fovy=60)
        frame = world.worldbody.attach(uav)
        frame.add("freejoint", name="root")
        frame.pos = tuple(float(v) for v in p)
        frame.quat = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))
    return world


def _map_extent(starts: np.ndarray, goal: np.ndarray, obstacles) -> tuple[float, float, float, float]:
    """xmin, ymin, xmax, ymax of starts, goal and obstacles."""
    pts = [starts[:, :2], goal[None, :2]]
    for spec in obstacles:
        pts.append(np.asarray(spec.center[:2], float)[None, :])
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
