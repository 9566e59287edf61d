"""Thin script: ``python benchmarks/physics_rough.py --help`` (the code:
tactile_nlp/bench/rough_logs.py)."""

import sys

from tactile_nlp.bench.rough_logs import main

if __name__ == "__main__":
    sys.exit(main())
