"""data: the contact log, its time line, the simulator, importers of recorded pushes.

Modules: commanded, contact_log, force_contacts, mit_push, outline, simulator, timeline.
May import: base, model (tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
