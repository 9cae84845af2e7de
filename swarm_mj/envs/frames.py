"""`render_mode="rgb_array"`: the current state drawn by the videos' off-screen renderer.

The same renderer (`swarm_mj.video.render.make_renderer`: MuJoCo's `Renderer` with the videos' quality
settings, `QUALITY_VIDEO`) and the same free-camera rules (`swarm_mj.video.camera.plan`, planned here from
the start, the present and the goal, so the overview keeps its direction of travel); no overlays
and no status line (those come from a finished run's log: `swarm-mj run` writes the video).
"""

from __future__ import annotations

from swarm_mj.video import gl

gl.ensure_backend()  # before the first `import mujoco`, if nobody chose a backend yet

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from swarm_mj.video import camera  # noqa: E402
from swarm_mj.video.render import VideoSpec, make_renderer  # noqa: E402


class FrameRenderer:
    """(height, width, 3) uint8 pictures of a model's current state; the GL context is made on first use
    and again when the model changes (a new seed's world)."""

    def __init__(self, width: int = 640, height: int = 480, camera_kind: str = "overview") -> None:
        self.spec = VideoSpec(width=width, height=height, camera=camera_kind)
        self._renderer: mujoco.Renderer | None = None
        self._model: mujoco.MjModel | None = None
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.option = mujoco.MjvOption()

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, start: np.ndarray, goal: np.ndarray,
               pos: np.ndarray | None = None) -> np.ndarray:
        """The picture of `data`; start, goal (n, 3) m frame the camera with the UAVs' positions `pos`
        (default: the first n free joints' positions)."""
        if self._model is not model:
            self.close()
            self._renderer, self._model = make_renderer(model, self.spec), model
        n = len(start)
        pos = data.qpos[:7 * n].reshape(n, 7)[:, :3] if pos is None else pos
        s = self.spec
        path = camera.plan(model, np.stack([start, pos, goal]), s.camera, s.fps, s.width, s.height, 0.0, lift=False)
        path.apply(self.cam, 1)
        mujoco.mj_camlight(model, data)
        self._renderer.update_scene(data, camera=self.cam, scene_option=self.option)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer, self._model = None, None
