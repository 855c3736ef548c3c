"""Training the critical-region predictors: labelled data from OMPL plans on generated maps and
scenes, the training loops, and their metrics.
"""
