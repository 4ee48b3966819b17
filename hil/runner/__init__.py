"""HIL experiments: run the swarm in the simulated world and evaluate each robot's store."""
