"""Stage 5 of SHARP: A* over options, the refinement of a plan by learning its options on
demand, the composed policy that executes it, the solver (Algorithm 1) and its result.
"""
