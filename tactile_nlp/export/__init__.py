"""export: CasADi-generated C of the batch solver and of the tracker.

Modules: codegen, tracker.
May import: base, model, data, nlp, config, posterior, estimate, online, explore, output
(tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
