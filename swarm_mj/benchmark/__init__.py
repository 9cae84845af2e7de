"""`swarm-mj bench`: the loop, planner, video and scaling timings, against raw MuJoCo."""
