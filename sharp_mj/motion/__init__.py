"""Motion planning: the configuration spaces, the OMPL adapter (the only module that imports
OMPL) and the arm's inverse kinematics (mink).
"""
