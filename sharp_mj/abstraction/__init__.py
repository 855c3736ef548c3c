"""Stage 1-2 of SHARP: the critical-region predictors (UNets) and the region-based Voronoi
diagram of their regions, which give abstract states, ``alpha`` and the neighbour relation, for a
map (planar bases) and for an arm's workspace.
"""
