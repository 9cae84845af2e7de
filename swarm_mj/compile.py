"""MJCF -> MjModel (model building: knows nothing of the closed loop)."""

from __future__ import annotations

import mujoco

from swarm_mj.gl import import_mjcf

mjcf = import_mjcf()  # dm_control.mjcf without its GL renderer: no EGL needed


def compile_model(root: mjcf.RootElement) -> mujoco.MjModel:
    """Compile a generated model with its assets (raises ValueError with MuJoCo's message on failure)."""
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
