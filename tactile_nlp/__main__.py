"""``python -m tactile_nlp``: the same command line as ``tactile-nlp``."""

import sys

from tactile_nlp.cli import main

sys.exit(main())
