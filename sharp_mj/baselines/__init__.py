"""The paper's baselines, flat SAC and RRT-replan, and one entry point for every method."""
