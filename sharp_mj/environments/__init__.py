"""The maps and scenes robots are put in: the fixed test buildings and shelves (S1-S2, L1-L3,
M1-M2) and the seeded generators of training floor plans and scenes.
"""
