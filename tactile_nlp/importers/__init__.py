"""Importers: recordings in foreign formats -> the project's contact log and problem file.

``mit_push``: the MIT pushing dataset (Yu, Bauza, Fazeli, Rodriguez, IROS 2016), one h5 push
and the block's outline; ``command`` adds ``tactile-nlp import <format>`` to the CLI.
"""
