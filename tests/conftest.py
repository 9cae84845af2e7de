"""Shared test setup: MuJoCo renders off-screen with EGL; choose it before mujoco is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
