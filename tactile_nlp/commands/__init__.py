"""commands: the sub-commands of the command line, one module each.

Modules: bench, calibrate, common, explore, export, export_tracker, import_data, solve,
sweep, track.
May import: base, model, data, nlp, config, posterior, estimate, online, explore, output,
export, bench, sweep (tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
