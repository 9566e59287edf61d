"""bench: the scaling benchmark and the peer solvers.

Modules: engine_logs, limit, real_physics, reference_simulator, report, rough_logs, runner,
short_logs, trace.
May import: base, model, data, nlp, config, posterior, estimate, online, explore, output,
export (tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
