"""swarm-mj: a MuJoCo simulator for quadrotor swarms (the simulator side; flight software lives in `controllers`)."""
