"""Scene markers drawn into a replayed frame: trails, the goal, formation slots and virtual targets.

Also the UAV colour palette shared by the video (`render.py`) and the plots (`plots.py`), so UAV3 is
the same colour everywhere. MuJoCo is imported lazily: `plots.py` imports this module for the palette
and must not bind MuJoCo's GL backend before `gl.select_backend()` has run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swarm_mj.loop.log import RunLog
from swarm_mj.model.palette import GOAL_COLOR, SHADOW_RGBA, UAV_COLORS, VT_COLOR  # noqa: F401 (annotate imports them here)

if TYPE_CHECKING:
    import mujoco


GOAL_ALPHA = 0.3  # the goal sphere: translucent, so a UAV at the goal shows through it (drawn after opaque geoms)
SLOT_ALPHA = 0.35  # formation slot spheres, in the follower's colour


def uav_color(i: int, alpha: float = 1.0) -> np.ndarray:
    """RGBA (4,) float32 colour of UAV `i` (0-based)."""
    rgb = UAV_COLORS[i % len(UAV_COLORS)]
    return np.array([*rgb, alpha], dtype=np.float32)


def uav_colors(n: int, alpha: float = 1.0) -> np.ndarray:
    """RGBA (n, 4) float32 colours of UAVs 0..n-1."""
    return np.stack([uav_color(i, alpha) for i in range(n)])


@dataclass(frozen=True, eq=False)
class OverlayData:
    """What to draw over the replay. Positions are world-frame metres."""

    trails: bool = True  # each UAV's recent path in its colour
    goal: np.ndarray | None = None  # (3,) goal position; a translucent gold sphere on a pole ending below it
    show_slots: bool = True  # log.slots[k]: formation slots, small translucent spheres
    show_virtual_targets: bool = True  # log.virtual_target[k] where log.vt_active[k]
    trail_seconds: float | None = 4.0  # trail length in seconds; None: the whole path so far
    trail_segments: int = 24  # at most this many line segments per UAV trail (each is one draw call)
    trail_width_px: float = 3.0  # px, trail line width
    ground_shadows: bool = True  # a soft dark disc on the ground under each UAV: a cheap height cue
    slot_radius: float = 0.12  # m
    goal_radius: float = 0.35  # m
    # m; > 0: a translucent sphere in each UAV's colour round it, for an airframe too small to see at
    # the swarm's scale (`halo_for`: a Crazyflie is a few pixels where the camera holds the whole swarm)
    uav_halo_radius: float = 0.0


HALO_BELOW_RADIUS_M = 0.15  # airframes with a rotor-tip radius below this get a halo in the video
HALO_RADIUS_M = 0.25
HALO_ALPHA = 0.45


def halo_for(airframe_radius_m: float) -> float:
    """`OverlayData.uav_halo_radius` for an airframe of this rotor-tip radius: 0 for the X2 (0.36 m)."""
    return HALO_RADIUS_M if airframe_radius_m < HALO_BELOW_RADIUS_M else 0.0


class _GeomAdder:
    """Appends MjvGeoms to a scene, stopping silently at scene.maxgeom."""

    def __init__(self, scene: "mujoco.MjvScene") -> None:
        import mujoco

        self.mujoco = mujoco
        self.scene = scene
        self.eye = np.eye(3).ravel()
        self.zero = np.zeros(3)

    def _next(self) -> "mujoco.MjvGeom | None":
        if self.scene.ngeom >= self.scene.maxgeom:
            return None
        geom = self.scene.geoms[self.scene.ngeom]
        self.scene.ngeom += 1
        return geom

    @staticmethod
    def _finish(geom: "mujoco.MjvGeom", rgba: np.ndarray) -> None:
        geom.castshadow = 0  # markers are not objects: no shadows from them when shadows are on
        geom.transparent = int(rgba[3] < 1.0)

    def sphere(self, pos: np.ndarray, radius: float, rgba: np.ndarray, emission: float = 0.2) -> None:
        geom = self._next()
        if geom is None:
            return
        self.mujoco.mjv_initGeom(
            geom, self.mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, radius), np.asarray(pos, float), self.eye,
            np.asarray(rgba, np.float32),
        )
        geom.emission = emission
        self._finish(geom, rgba)

    def disc(self, pos: np.ndarray, radius: float, rgba: np.ndarray) -> None:
        # mjv_initGeom reads sizes as model geom_size does: a cylinder is (radius, half-height)
        geom = self._next()
        if geom is None:
            return
        self.mujoco.mjv_initGeom(
            geom, self.mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([radius, 0.002, 0.0]), np.asarray(pos, float),
            self.eye, np.asarray(rgba, np.float32),
        )
        geom.specular = 0.0
        self._finish(geom, rgba)

    def box(self, pos: np.ndarray, half: float, mat: np.ndarray, rgba: np.ndarray, emission: float = 0.4) -> None:
        geom = self._next()
        if geom is None:
            return
        self.mujoco.mjv_initGeom(
            geom, self.mujoco.mjtGeom.mjGEOM_BOX, np.full(3, half), np.asarray(pos, float), mat.ravel(),
            np.asarray(rgba, np.float32),
        )
        geom.emission = emission
        self._finish(geom, rgba)

    def capsule(self, a: np.ndarray, b: np.ndarray, width: float, rgba: np.ndarray, emission: float = 0.3) -> None:
        self.connector(self.mujoco.mjtGeom.mjGEOM_CAPSULE, a, b, width, rgba, emission)

    def lines(self, a: np.ndarray, b: np.ndarray, width_px: float, rgba: np.ndarray) -> None:
        """Line segments a[k] -> b[k] ((m, 3) each), `width_px` wide, in colours rgba (m, 4), lit fully
        (emission 1). The connector geometry (`line_frames`) is computed for all of them at once."""
        kind = self.mujoco.mjtGeom.mjGEOM_LINE
        size, mat = line_frames(a, b, width_px)
        pos = np.asarray(a, float)
        rgba = np.asarray(rgba, np.float32)
        init, geoms = self.mujoco.mjv_initGeom, self.scene.geoms
        k0 = self.scene.ngeom
        m = min(len(pos), self.scene.maxgeom - k0)
        for k in range(m):
            geom = geoms[k0 + k]
            init(geom, kind, size[k], pos[k], mat[k], rgba[k])
            geom.emission = 1.0
            geom.castshadow = 0
            geom.transparent = int(rgba[k, 3] < 1.0)
        self.scene.ngeom = k0 + m

    def connector(self, kind: int, a: np.ndarray, b: np.ndarray, width: float, rgba: np.ndarray, emission: float) -> None:
        geom = self._next()
        if geom is None:
            return
        self.mujoco.mjv_initGeom(geom, kind, np.zeros(3), self.zero, self.eye, np.asarray(rgba, np.float32))
        self.mujoco.mjv_connector(geom, kind, width, np.asarray(a, float), np.asarray(b, float))
        geom.emission = emission
        self._finish(geom, rgba)


def line_frames(a: np.ndarray, b: np.ndarray, width_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(size (m, 3), mat (m, 9)) that `mjv_connector(geom, mjGEOM_LINE, width_px, a, b)` gives each
    segment a[k] -> b[k]: size (width, width, length), mat the least rotation taking z onto b - a
    (MuJoCo's mju_quatZ2Vec then mju_quat2Mat)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    length = np.linalg.norm(d, axis=1)
    v = d / np.maximum(length, 1e-15)[:, None]
    s = np.hypot(v[:, 0], v[:, 1])  # |z x v|
    ang = np.arctan2(s, v[:, 2])
    ok = s >= 1e-15  # mjMINVAL
    ax = np.where(ok[:, None], np.stack([-v[:, 1], v[:, 0]], axis=1) / np.where(ok, s, 1.0)[:, None], 0.0)
    half = np.where(ok, ang / 2, np.where(v[:, 2] < 0, np.pi / 2, 0.0))  # straight down: a half turn about x
    ax[~ok & (v[:, 2] < 0), 0] = 1.0
    w, x, y = np.cos(half), ax[:, 0] * np.sin(half), ax[:, 1] * np.sin(half)  # z component is 0
    mat = np.stack([1 - 2 * y * y, 2 * x * y, 2 * w * y,
                    2 * x * y, 1 - 2 * x * x, -2 * w * x,
                    -2 * w * y, 2 * w * x, 1 - 2 * (x * x + y * y)], axis=1)
    size = np.stack([np.full(len(d), width_px), np.full(len(d), width_px), length], axis=1)
    return size, mat


# A cube turned 45 deg about x then y: a diamond marker for virtual targets.
_c, _s = np.cos(np.pi / 4), np.sin(np.pi / 4)
_DIAMOND = (np.array([[1, 0, 0], [0, _c, -_s], [0, _s, _c]]) @ np.array([[_c, 0, _s], [0, 1, 0], [-_s, 0, _c]]))


def add_overlays(scene: "mujoco.MjvScene", log: RunLog, k: int, overlay: OverlayData) -> None:
    """Append the overlay geoms for log sample `k` to `scene` (call after `renderer.update_scene`).

    Adds at most `scene.maxgeom - scene.ngeom` geoms; what does not fit is dropped.
    """
    n_total = log.samples
    k = int(np.clip(k, 0, n_total - 1))
    trail = None
    if overlay.trails and k > 0:
        dt = float(log.dt) if log.dt > 0 else float(np.median(np.diff(log.t[:n_total])))
        first = 0 if overlay.trail_seconds is None else max(0, k - int(round(overlay.trail_seconds / dt)))
        step = max(1, int(np.ceil((k - first) / max(1, overlay.trail_segments))))
        idx = np.arange(k, first - 1, -step)[::-1]  # always ends exactly at k (the UAV's current position)
        if idx[0] != first:
            idx = np.concatenate([[first], idx])
        trail = log.pos[idx]
    add_markers(scene, overlay, log.pos[k], log.slots[k], log.vt_active[k], log.virtual_target[k], trail)


def add_markers(scene: "mujoco.MjvScene", overlay: OverlayData, pos: np.ndarray, slots: np.ndarray | None,
                vt_active: np.ndarray | None, virtual_target: np.ndarray | None,
                trail: np.ndarray | None = None) -> None:
    """Append the markers for one instant: UAV positions (n, 3), slots (n, 3), virtual targets (n, 3)
    where vt_active (n,), and trail points (m, n, 3) oldest first (None: no trails).

    The replay (`add_overlays`) and the live viewer (`viewer.py`, into `user_scn`) both draw with it.
    """
    add = _GeomAdder(scene)
    n = len(pos)

    if overlay.goal is not None:
        goal = np.asarray(overlay.goal, float).reshape(3)
        # the pole stops below the sphere and the sphere is translucent: the leader arriving at the
        # goal stays in sight (an opaque gold sphere hid it)
        if goal[2] > overlay.goal_radius:
            pole_top = goal - np.array([0.0, 0.0, overlay.goal_radius])
            add.capsule(np.array([goal[0], goal[1], 0.0]), pole_top, 0.03, np.array([*GOAL_COLOR, 1.0], np.float32))
        add.sphere(goal, overlay.goal_radius, np.array([*GOAL_COLOR, GOAL_ALPHA], np.float32), emission=0.5)

    if overlay.trails and trail is not None and len(trail) > 1:
        m = len(trail)
        a, b = trail[:-1].transpose(1, 0, 2), trail[1:].transpose(1, 0, 2)  # (n, m - 1, 3): UAV by UAV
        rgba = np.empty((n, m - 1, 4), np.float32)
        rgba[..., :3] = UAV_COLORS[np.arange(n) % len(UAV_COLORS), None, :]
        rgba[..., 3] = 0.3 + 0.7 * np.arange(1, m) / (m - 1)  # older segments fainter
        keep = (np.square(b - a).sum(axis=2) >= 1e-8).ravel()  # no zero-length segments
        add.lines(a.reshape(-1, 3)[keep], b.reshape(-1, 3)[keep], overlay.trail_width_px, rgba.reshape(-1, 4)[keep])

    if overlay.ground_shadows:
        for i in range(n):
            x, y, z = pos[i]
            if z > 0.05:
                alpha = SHADOW_RGBA[3] / (1.0 + 0.08 * z)
                add.disc(np.array([x, y, 0.004]), 0.3 + 0.02 * z, np.array([*SHADOW_RGBA[:3], alpha], np.float32))

    if overlay.uav_halo_radius > 0.0:
        for i in range(n):
            add.sphere(pos[i], overlay.uav_halo_radius, uav_color(i, HALO_ALPHA), emission=0.4)

    if overlay.show_slots and slots is not None:
        for i in range(1, n):  # the leader's slot is the leader itself
            add.sphere(slots[i], overlay.slot_radius, uav_color(i, SLOT_ALPHA), emission=0.3)

    if overlay.show_virtual_targets and vt_active is not None and virtual_target is not None:
        magenta = np.array([*VT_COLOR, 0.9], np.float32)
        line = np.array([*VT_COLOR, 0.45], np.float32)
        for i in np.flatnonzero(vt_active):
            vt = virtual_target[i]
            add.box(vt, 0.12, _DIAMOND, magenta)
            add.capsule(pos[i], vt, 0.012, line)
