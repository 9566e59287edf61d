"""nlp: the term registry, the variable layout, the symbolic NLP (CasADi).

Modules: assembly, formulation, free_space, functions, layout, terms.
May import: base, model, data (tactile_nlp/layers.py; tests/architecture holds the code to
it).
"""
