"""output: files and figures of a solve or a track.

Modules: explore_figures, figures, import_files, report, style, track_figures,
uncertainty_figures.
May import: base, model, data, nlp, config, posterior, estimate, online, explore
(tactile_nlp/layers.py; tests/architecture holds the code to it).
"""
