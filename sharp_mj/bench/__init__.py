"""The evaluation harness: the grid of methods, robots, maps, noise levels and trials, its
resumable results file, and the report that draws the paper's figures from it.
"""
