"""Stage 4 of SHARP: option policies learned with SAC under stochastic control (profiles,
policies, evaluation, the option library, option priors, handover checks, parallel learning).
"""
