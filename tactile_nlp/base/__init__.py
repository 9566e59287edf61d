"""base: signals and interrupts, atomic files, the result record (result.json).

Modules: fileio, interrupts, record, stderr_filter.
May import: nothing of the package (tactile_nlp/layers.py; tests/architecture holds the code
to it).
"""
