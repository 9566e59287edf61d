"""posterior: the posterior covariance of a solved NLP and its noise components.

Modules: chain_linalg, covariance, motion_noise, robust_covariance, robust_posterior,
uncertainty.
May import: base, model, data, nlp, config (tactile_nlp/layers.py; tests/architecture holds
the code to it).
"""
