"""The run's PNG plots (matplotlib), drawn in helper processes while the swarm flies."""
