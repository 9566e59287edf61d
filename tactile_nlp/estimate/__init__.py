"""estimate: guesses, stages, the IPOPT solve, checks, metrics, the pipeline.

Modules: calibrate, calibration_check, continuation, data_checks, diagnostics,
initial_guess, iterate_cache, metrics, outcome, partial_logs, physics_choice, pipeline,
plausibility, radius_search, solve_progress, solver, stages.
May import: base, model, data, nlp, config, posterior (tactile_nlp/layers.py;
tests/architecture holds the code to it).
"""
