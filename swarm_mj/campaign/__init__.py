"""Campaigns of many flights: `swarm-mj sweep`, its state, its statistics, executors, robustness tables."""
