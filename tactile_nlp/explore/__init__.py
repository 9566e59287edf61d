"""explore: active exploration: policies that choose the probe's next action.

Modules: information, loop, policies, state.
May import: base, model, data, nlp, config, posterior, estimate, online
(tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
