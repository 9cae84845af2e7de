"""MJCF -> MjModel (model building: knows nothing of the closed loop)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco

if TYPE_CHECKING:
    from dm_control import mjcf


def compile_model(root: mjcf.RootElement) -> mujoco.MjModel:
    """Compile a generated model with its assets (raises ValueError with MuJoCo's message on failure)."""
    return compile_xml(root.to_xml_string(), root.get_assets())


def compile_xml(xml: str, assets: dict[str, bytes]) -> mujoco.MjModel:
    """Compile MJCF text with its assets (what `compile_model` does with a generated model's)."""
    return mujoco.MjModel.from_xml_string(xml, assets)
