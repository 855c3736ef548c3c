"""Replay tooling for sharp-mj recordings."""
