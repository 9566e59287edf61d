"""Thin script: ``python benchmarks/physics_logs.py --help`` (the code:
tactile_nlp/bench/engine_logs.py)."""

import sys

from tactile_nlp.bench.engine_logs import main

if __name__ == "__main__":
    sys.exit(main())
