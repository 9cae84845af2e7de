"""Benchmark replay rendering: render + encode frames of a five-UAV flight among ~20 obstacles.

Compares MuJoCo's default visual quality, the settings videos use (`render.QUALITY_VIDEO`) and
everything off, at 640x480, and writes a JSON table.

    python scripts/bench_render.py [--frames 300] [--out bench/render.json] [--keep-videos DIR]

The scene is built here (quadrotor-like bodies: a hull, four arms and four rotor disks, a
checkered ground, a skybox, a directional light that casts shadows), so the numbers do not depend
on the world builder's current state.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from swarm_mj.video import gl

gl.select_backend(os.environ.get("MUJOCO_GL") or None)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from swarm_mj.video import render  # noqa: E402
from swarm_mj.loop.log import RunLog  # noqa: E402
from swarm_mj.video.overlays import UAV_COLORS, OverlayData  # noqa: E402

FORMATION = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)  # the paper's V


def _uav_xml(i: int) -> str:
    r, g, b = UAV_COLORS[i % len(UAV_COLORS)]
    arms = []
    for k, (x, y) in enumerate([(0.14, 0.18), (-0.14, 0.18), (-0.14, -0.18), (0.14, -0.18)]):
        arms.append(
            f'<geom type="capsule" fromto="0 0 0 {x} {y} 0.02" size="0.015" rgba="0.2 0.2 0.2 1"/>'
            f'<geom name="uav{i + 1}_rotor{k}" type="cylinder" pos="{x} {y} 0.035" size="0.13 0.005"'
            f' rgba="{r:.3f} {g:.3f} {b:.3f} 0.55"/>'
        )
    return (
        f'<body name="uav{i + 1}" pos="0 0 2"><freejoint/>'
        f'<geom type="box" size="0.09 0.06 0.035" rgba="{r:.3f} {g:.3f} {b:.3f} 1" mass="0.325"/>'
        + "".join(arms)
        + "</body>"
    )


def build_scene_xml(n_uav: int = 5, n_obstacles: int = 20, seed: int = 0) -> str:
    """MJCF of a representative world: ground, sky, light, `n_uav` free UAV bodies, obstacles."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for k in range(n_obstacles):
        x = rng.uniform(6, 36)
        y = rng.choice([-1, 1]) * rng.uniform(3.5, 12)
        if k % 4 == 3:
            hx, hy, hz, yaw = rng.uniform(0.3, 0.8), rng.uniform(0.5, 1.5), 3.0, rng.uniform(0, 180)
            obstacles.append(
                f'<geom name="obstacle_{k:02d}" type="box" pos="{x:.2f} {y:.2f} {hz}" size="{hx:.2f} {hy:.2f} {hz}"'
                f' euler="0 0 {yaw:.1f}" material="obstacle"/>'
            )
        else:
            r = rng.uniform(0.3, 0.8)
            obstacles.append(
                f'<geom name="obstacle_{k:02d}" type="cylinder" pos="{x:.2f} {y:.2f} 3" size="{r:.2f} 3"'
                f' material="obstacle"/>'
            )
    return f"""
<mujoco model="bench_world">
  <visual><headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5"/><global offwidth="640" offheight="480"/></visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.72 0.9" rgb2="0.95 0.97 1" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.32" rgb2="0.42 0.46 0.42"
             width="512" height="512"/>
    <material name="ground" texture="grid" texrepeat="20 20" reflectance="0.2"/>
    <material name="obstacle" rgba="0.55 0.5 0.45 1"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 30" dir="0.3 0.2 -1" castshadow="true"/>
    <geom name="ground" type="plane" size="60 60 0.1" pos="20 0 0" material="ground"/>
    {''.join(obstacles)}
    {''.join(_uav_xml(i) for i in range(n_uav))}
  </worldbody>
</mujoco>"""


def synthetic_log(model: mujoco.MjModel, n_uav: int = 5, duration_s: float = 10.0, rate_hz: float = 100.0) -> RunLog:
    """A V formation flying +x at ~4 m/s with a gentle weave, logged at `rate_hz`."""
    n = int(round(duration_s * rate_hz)) + 1
    log = RunLog(n_uav=n_uav, nq=model.nq, dt=1.0 / rate_hz, capacity=n)
    t = np.arange(n) / rate_hz
    leader = np.stack([4.0 * t, 1.5 * np.sin(0.5 * t), 2.0 + 0.3 * np.sin(0.8 * t)], axis=1)
    vel = np.gradient(leader, t, axis=0)
    yaw = np.arctan2(vel[:, 1], vel[:, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    off = FORMATION[:n_uav] if n_uav <= len(FORMATION) else np.array([[-k, 0, 0] for k in range(n_uav)], float)
    for i in range(n_uav):
        world_off = np.stack([c * off[i, 0] - s * off[i, 1], s * off[i, 0] + c * off[i, 1], np.zeros(n)], axis=1)
        p = leader + world_off + 0.05 * np.sin(t[:, None] * (1.3 + 0.2 * i) + i)
        log.pos[:, i] = p
        log.vel[:, i] = np.gradient(p, t, axis=0)
        log.slots[:, i] = leader + world_off
        log.formation_error[:, i] = np.linalg.norm(p - log.slots[:, i], axis=1)
        quat = np.stack([np.cos(yaw / 2), np.zeros(n), np.zeros(n), np.sin(yaw / 2)], axis=1)
        log.quat[:, i] = quat
        adr = model.jnt_qposadr[model.body(f"uav{i + 1}").jntadr[0]]
        log.qpos[:, adr : adr + 3] = p
        log.qpos[:, adr + 3 : adr + 7] = quat
    log.t[:] = t
    log.vt_active[:, 1] = (t > 3) & (t < 5)
    log.virtual_target[:, 1] = log.pos[:, 1] + np.array([1.5, 1.0, 0.0])
    log.count = n
    return log


def bench(frames: int, keep: Path | None) -> dict:
    model = mujoco.MjModel.from_xml_string(build_scene_xml())
    fps = 30
    log = synthetic_log(model, duration_s=frames / fps)
    goal = np.array([frames / fps * 4.0 + 4.0, 0.0, 2.0])
    overlay = OverlayData(goal=goal)
    cases = {
        "mujoco_defaults": render.QUALITY_DEFAULT,
        "chosen (QUALITY_VIDEO)": render.QUALITY_VIDEO,
        "all_off (QUALITY_FAST)": render.QUALITY_FAST,
    }
    results = []
    tmpdir = Path(tempfile.mkdtemp(prefix="bench_render_"))
    for name, quality in cases.items():
        spec = render.VideoSpec(fps=fps, width=640, height=480, quality=quality)
        # render only (frames discarded), then render + encode into an MP4
        t0 = time.perf_counter()
        n_r = sum(1 for _ in render.iter_frames(render.Footage(model, log, spec, overlay, "bench | render only")))
        t_render = time.perf_counter() - t0
        out = (keep or tmpdir) / f"{name.split()[0]}.mp4"
        t0 = time.perf_counter()
        n_v = render.render_video(render.Footage(model, log, spec, overlay, "bench | render + encode"), out)
        t_video = time.perf_counter() - t0
        row = {
            "case": name,
            "shadows": quality.shadows,
            "shadowsize": quality.shadowsize,
            "reflections": quality.reflections,
            "offsamples": quality.offsamples,
            "frames": n_v,
            "render_fps": round(n_r / t_render, 1),
            "render_encode_fps": round(n_v / t_video, 1),
            "render_encode_s": round(t_video, 2),
            "mp4_bytes": out.stat().st_size,
        }
        results.append(row)
        print(
            f"{name:24s} shadows={str(quality.shadows):5s} map={quality.shadowsize:4d} refl={str(quality.reflections):5s}"
            f" msaa={quality.offsamples}  render {row['render_fps']:5.1f} fps   render+encode "
            f"{row['render_encode_fps']:5.1f} fps ({t_video:.1f} s)",
            flush=True,
        )
    return {
        "frames": frames,
        "width": 640,
        "height": 480,
        "n_uav": 5,
        "n_obstacles": 20,
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "mujoco": mujoco.__version__,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "results": results,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("bench/render.json"))
    parser.add_argument("--keep-videos", type=Path, default=None, help="write the MP4s here")
    args = parser.parse_args(argv)
    gl.check_rendering()
    if args.keep_videos:
        args.keep_videos.mkdir(parents=True, exist_ok=True)
    report = bench(args.frames, args.keep_videos)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
