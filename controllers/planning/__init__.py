"""The swarm's path planning: APF force terms, formation geometry, obstacle geometry, the planner.

NumPy only (flight software): never imports MuJoCo or the simulator. `controllers.planning.planner`
is the entry point (`SwarmPlanner`, `FormationSpec`); the math is written out in docs/apf_math.md.
"""
