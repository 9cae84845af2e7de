"""The closed loop: the simulation's policy, its inner physics steps, rotors, sensing, disturbances, logs."""
