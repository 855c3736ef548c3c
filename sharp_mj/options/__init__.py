"""Stage 3 of SHARP: centroid and interface options between neighbouring abstract states, their
guides (clear motion plans), the pseudo-reward they define, the guide follower, the termination
and handover rule, and the option task an option policy is learned in.
"""
