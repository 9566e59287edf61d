"""The package's layers, bottom to top: a module imports only from its own layer or below,
and no two modules import each other, directly or round a loop (lazy imports inside
functions count; ``if TYPE_CHECKING:`` imports, which never run, do not).
``tests/test_layers.py`` holds the code to this.

The top-level modules (``cli``, ``__main__``, ``api``, this one and ``__init__``) sit above
every layer.
"""

from __future__ import annotations

LAYERS: tuple[tuple[str, str], ...] = (
    ("base", "signals and interrupts, atomic files, the result record (result.json)"),
    ("model", "geometry and the pushing mechanics (numpy and CasADi only)"),
    ("data", "the contact log, its time line, the simulator, importers of recorded pushes"),
    ("nlp", "the term registry, the variable layout, the symbolic NLP (CasADi)"),
    ("config", "the problem file: settings sections, schema, YAML reading, the Problem"),
    ("posterior", "the posterior covariance of a solved NLP and its noise components"),
    ("estimate", "guesses, stages, the IPOPT solve, checks, metrics, the pipeline"),
    ("online", "the moving-horizon tracker, its window and arrival cost, replay"),
    ("explore", "active exploration: policies that choose the probe's next action"),
    ("output", "files and figures of a solve or a track"),
    ("export", "CasADi-generated C of the batch solver and of the tracker"),
    ("bench", "the scaling benchmark and the peer solvers"),
    ("sweep", "resumable parallel studies over many variants of a problem"),
    ("commands", "the sub-commands of the command line, one module each"),
)

TOP_LEVEL = "top"  # modules directly in tactile_nlp/ (cli, __main__, api, layers, __init__)


def layer_of(module: str) -> str:
    """The layer of a dotted module name below ``tactile_nlp`` (e.g. ``estimate.pipeline``)."""
    head = module.split(".", 1)[0]
    names = [name for name, _ in LAYERS]
    return head if head in names and "." in module or head in names else TOP_LEVEL


def rank(layer: str) -> int:
    """Position of a layer, bottom 0; the top-level modules above all."""
    names = [name for name, _ in LAYERS]
    return names.index(layer) if layer in names else len(names)
