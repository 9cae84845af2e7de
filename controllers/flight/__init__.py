"""Flight software for one quadrotor type: the built-in flight controllers (cascade, se3), the mixer,
vehicle parameters, rotations and reference trajectories. NumPy only; never imports the simulator."""
