"""The ground every stage stands on: robots, worlds and collision, control noise, maps,
seeds and random streams, events, errors, argument checks, files and the floating-point profile.
"""
