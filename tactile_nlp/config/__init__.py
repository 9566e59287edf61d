"""config: the problem file: settings sections, schema, YAML reading, the Problem.

Modules: coarse, data_settings, estimation_settings, ipopt, limits, online_settings,
physics_profile, problem, schema, world_settings, yaml_io.
May import: base, model, data, nlp (tactile_nlp/layers.py; tests/architecture holds the code
to it).
"""
