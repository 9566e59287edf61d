"""model: geometry and the pushing mechanics (numpy and CasADi only).

Modules: geometry, mechanics.
May import: base (tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
