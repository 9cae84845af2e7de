"""Camera paths for the replay video: free cameras planned from the whole run, smoothed over time.

- overview: follows the swarm's centroid and frames its spread, from behind-left at 40 deg down;
  where an obstacle would hide UAVs from there (checked per frame with `mj_multiRay` from the
  camera's eye to every UAV), it climbs, up to straight down, and comes back down after.
- chase: behind and above the leader, looking along the formation's heading.
- top: straight down over the centroid.
- `area_camera`: one fixed camera that holds a set of points (start, goal, the paths, obstacles) in
  view for the whole video; `scripts/compare_planners.py` gives it to both panes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: Elevations (deg) the overview tries, in order, when UAVs are hidden from the usual -40 deg.
LIFT_ELEVATIONS = (-40.0, -52.0, -64.0, -76.0, -89.0)
LIFT_CHECK_S = 0.2  # s between occlusion checks (the path is smoothed afterwards)
LIFT_LEAD_S = 1.2  # s: the camera starts to climb this long before UAVs would be hidden
OCCLUDER_GROUPS = np.array([1, 0, 0, 0, 0, 0], np.uint8)  # geom group 0: obstacles and ground (UAVs are 2, 3)


@dataclass(frozen=True)
class CameraPath:
    """A free camera per frame: lookat (F, 3) m, distance (F,) m, azimuth and elevation (F,) deg."""

    lookat: np.ndarray
    distance: np.ndarray
    azimuth: np.ndarray
    elevation: np.ndarray

    def __len__(self) -> int:
        return len(self.distance)

    def eyes(self) -> np.ndarray:
        """(F, 3) camera positions, m (MuJoCo's free camera: eye = lookat - distance * forward)."""
        return eye_positions(self.lookat, self.distance, self.azimuth, self.elevation)

    def frame(self, j: int) -> "CameraPath":
        """The camera of frame j, as a one-frame path (frames past the end hold the last)."""
        j = min(j, len(self) - 1)
        return CameraPath(self.lookat[j:j + 1], self.distance[j:j + 1], self.azimuth[j:j + 1], self.elevation[j:j + 1])

    def apply(self, cam: mujoco.MjvCamera, j: int) -> None:
        j = min(j, len(self) - 1)
        cam.lookat[:] = self.lookat[j]
        cam.distance = float(self.distance[j])
        cam.azimuth = float(self.azimuth[j])
        cam.elevation = float(self.elevation[j])


def eye_positions(lookat: np.ndarray, distance: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    az, el = np.deg2rad(azimuth), np.deg2rad(elevation)
    forward = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    return lookat - distance[..., None] * forward


def smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Zero-phase Gaussian smoothing along axis 0, edges held (x: (F,) or (F, k))."""
    if sigma_frames < 0.5 or len(x) < 3:
        return x.copy()
    half = int(np.ceil(3 * sigma_frames))
    kern = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_frames) ** 2)
    kern /= kern.sum()
    x2 = x.reshape(len(x), -1)
    padded = np.concatenate([np.repeat(x2[:1], half, 0), x2, np.repeat(x2[-1:], half, 0)])
    out = np.stack([np.convolve(padded[:, c], kern, mode="valid") for c in range(x2.shape[1])], axis=1)
    return out.reshape(x.shape)


def _running_min(x: np.ndarray, half: int) -> np.ndarray:
    """Minimum of x over the window [j - half, j + half] (edges clipped)."""
    if half <= 0 or len(x) < 2:
        return x.copy()
    padded = np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])])
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    return windows.min(axis=1)


def headings(p: np.ndarray, fps: int, default: float) -> np.ndarray:
    """Direction of travel (rad, unwrapped) of positions p (F, 3), held where the motion is slow."""
    f = len(p)
    lag = max(1, int(round(0.5 * fps)))
    d = p[np.minimum(np.arange(f) + lag, f - 1)] - p[np.maximum(np.arange(f) - lag, 0)]
    speed = np.linalg.norm(d[:, :2], axis=1) / (2 * lag / fps)
    raw = np.arctan2(d[:, 1], d[:, 0])
    out = np.empty(f)
    last = default
    valid = np.flatnonzero(speed > 0.2)
    if len(valid):
        last = raw[valid[0]]
    for j in range(f):
        if speed[j] > 0.2:
            last = last + (raw[j] - last + np.pi) % (2 * np.pi) - np.pi  # unwrap relative to the previous
        out[j] = last
    return out


def half_fov(model: mujoco.MjModel, width: int, height: int) -> float:
    """Half of the narrower field-of-view angle, rad."""
    half_v = np.deg2rad(model.vis.global_.fovy) / 2
    half_h = np.arctan(np.tan(half_v) * width / height)
    return float(min(half_v, half_h))


def plan(model: mujoco.MjModel, pos: np.ndarray, kind: str, fps: int, width: int, height: int,
         smoothing_s: float = 0.7, lift: bool = True) -> CameraPath:
    """The free-camera path of `kind` for UAV positions `pos` (F, n, 3) sampled at the frame times."""
    f = len(pos)
    sigma = smoothing_s * fps
    centroid = pos.mean(axis=1)  # (F, 3)
    spread = np.linalg.norm(pos - centroid[:, None, :], axis=2).max(axis=1)  # (F,) m
    # The whole run's direction of travel sets the overview and top azimuth (fixed: no swinging).
    travel = centroid[-1] - centroid[0]
    run_heading = float(np.arctan2(travel[1], travel[0])) if np.linalg.norm(travel[:2]) > 0.5 else np.pi / 2
    half = half_fov(model, width, height)

    if kind == "overview":
        radius = smooth(spread, sigma) + 3.0
        path = CameraPath(smooth(centroid, sigma), np.maximum(radius / np.sin(half), 8.0),
                          np.full(f, np.rad2deg(run_heading) + 35.0), np.full(f, LIFT_ELEVATIONS[0]))
        return lift_when_hidden(model, pos, path, fps, sigma) if lift else path
    if kind == "top":
        radius = smooth(spread, sigma) + 3.0
        return CameraPath(smooth(centroid, sigma), np.maximum(radius / np.tan(half), 16.0),
                          np.full(f, np.rad2deg(run_heading)), np.full(f, -89.9))
    # chase: behind and above the leader, looking along the formation heading
    leader = pos[:, 0, :]
    heading = smooth(headings(smooth(centroid, sigma), fps, run_heading), sigma)
    ahead = np.stack([np.cos(heading), np.sin(heading), np.zeros(f)], axis=1)
    return CameraPath(smooth(leader, 0.5 * sigma) + 2.0 * ahead, np.maximum(smooth(spread, sigma) * 2.5, 7.0),
                      np.rad2deg(heading), np.full(f, -22.0))


def hidden_fraction(model: mujoco.MjModel, data: mujoco.MjData, eye: np.ndarray, targets: np.ndarray) -> float:
    """Share of `targets` (n, 3) that an obstacle (geom group 0) hides from `eye` (3,)."""
    vec = targets - eye
    length = np.linalg.norm(vec, axis=1)
    unit = (vec / np.maximum(length, 1e-9)[:, None]).ravel()
    n = len(targets)
    geomid = np.full(n, -1, np.int32)
    dist = np.full(n, -1.0)
    mujoco.mj_multiRay(model, data, np.asarray(eye, float), unit, OCCLUDER_GROUPS, 1, -1, geomid, dist, None, n,
                       float(length.max()) + 1.0)
    hidden = (dist >= 0.0) & (dist < length - 0.3)  # something is hit well before the UAV
    return float(hidden.mean()) if n else 0.0


def lift_when_hidden(model: mujoco.MjModel, pos: np.ndarray, path: CameraPath, fps: int,
                     sigma: float) -> CameraPath:
    """`path` with its elevation raised (up to straight down) wherever obstacles would hide UAVs.

    Checked every LIFT_CHECK_S; each check takes the lowest of LIFT_ELEVATIONS from which no UAV is
    hidden (the highest if none is clear). The lift starts LIFT_LEAD_S early and is smoothed.
    """
    f = len(pos)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # obstacles are static: their poses are known without the log
    every = max(1, int(round(LIFT_CHECK_S * fps)))
    checks = np.arange(0, f, every)
    if checks[-1] != f - 1:
        checks = np.append(checks, f - 1)
    need = np.empty(len(checks))
    for c, j in enumerate(checks):
        need[c] = LIFT_ELEVATIONS[-1]
        for el in LIFT_ELEVATIONS:
            eye = eye_positions(path.lookat[j], path.distance[j:j + 1], path.azimuth[j:j + 1], np.array([el]))[0]
            if hidden_fraction(model, data, eye, pos[j]) == 0.0:
                need[c] = el
                break
    if np.all(need == LIFT_ELEVATIONS[0]):
        return path
    elevation = np.interp(np.arange(f), checks, need)
    elevation = _running_min(elevation, int(round(LIFT_LEAD_S * fps)))  # more negative = higher up
    elevation = smooth(elevation, sigma)
    return CameraPath(path.lookat, path.distance, path.azimuth, np.minimum(elevation, path.elevation))


def area_camera(model: mujoco.MjModel, points: np.ndarray, frames: int, width: int, height: int,
                heading_rad: float, elevation_deg: float = -62.0, margin: float = 1.15) -> CameraPath:
    """One fixed camera, looking along `heading_rad` from above, as close as it can be while all
    `points` (k, 3) stay in the picture (with `margin` to spare)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    az, el = heading_rad, np.deg2rad(elevation_deg)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.array([np.sin(az), -np.cos(az), 0.0])
    up = np.cross(right, forward)
    tan_v = np.tan(np.deg2rad(model.vis.global_.fovy) / 2) / margin
    tan_h = tan_v * width / height
    # centre the points in the picture plane, then back off until the widest one fits
    x, y = pts @ right, pts @ up
    centre = pts.mean(axis=0)
    centre += right * ((x.max() + x.min()) / 2 - centre @ right) + up * ((y.max() + y.min()) / 2 - centre @ up)
    rel = pts - centre
    depth = rel @ forward
    distance = float(np.max(np.maximum(np.abs(rel @ right) / tan_h, np.abs(rel @ up) / tan_v) - depth))
    distance = max(distance, 5.0)
    return CameraPath(np.repeat(centre[None], frames, 0), np.full(frames, distance),
                      np.full(frames, np.rad2deg(heading_rad)), np.full(frames, elevation_deg))


def obstacle_points(model: mujoco.MjModel) -> np.ndarray:
    """(k, 3) corners of the bounding boxes of the static geoms other than planes (the obstacles)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        # the corners of the geom's bounding box (model.geom_aabb: centre and half-sizes, geom frame)
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = centre + half * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        out.append(data.geom_xpos[g] + corners @ data.geom_xmat[g].reshape(3, 3).T)
    return np.concatenate(out) if out else np.zeros((0, 3))
