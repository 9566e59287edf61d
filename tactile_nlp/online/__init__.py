"""online: the moving-horizon tracker, its window and arrival cost, replay.

Modules: arrival, follow, replay, stream, tracker, window, window_solvers.
May import: base, model, data, nlp, config, posterior, estimate (tactile_nlp/layers.py;
tests/architecture holds the code to it).
"""
