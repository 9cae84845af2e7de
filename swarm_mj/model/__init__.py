"""Model building: airframe parameters and world MJCF (dm_control.mjcf), compiled to an MjModel, cached on disk."""
