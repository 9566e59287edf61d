"""Thin script: ``python benchmarks/real_physics.py --help`` (the code:
tactile_nlp/bench/real_physics.py)."""

import sys

from tactile_nlp.bench.real_physics import main

if __name__ == "__main__":
    sys.exit(main())
