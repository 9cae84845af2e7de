"""The swarm's path planning: APF force terms, formation geometry, obstacle geometry, the planner.

NumPy and numba (flight software): never imports MuJoCo or the simulator. Each stage's formula is
one numba kernel in the stage's own module (`PlanState.kernel` runs it compiled, or interpreted on the
engine "numpy"); the independent derivations that check them are in tests/oracles/. `swarm_mj.controllers.planning.planner`
is the entry point (`SwarmPlanner`, `FormationSpec`); the math is written out in docs/apf_math.md.
"""
