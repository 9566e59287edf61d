"""``tactile-nlp sweep``: run many variants of one problem, resumably and in parallel.

A sweep file names a base problem and its variants (``spec``: a matrix of key.path values,
named cases, or both); every case goes through the same code path as ``tactile-nlp solve``
in a worker process (``worker``), scheduled on a local process pool or a Dask cluster
(``runner``), and writes ``OUT/cases/<case_id>/result.json`` atomically; a rerun skips the
cases whose result holds the same settings (``store``, which also caches each distinct
simulated log once); a case that raises is written as ``failed.json`` and retried on the
next run; a worker that dies is detected and the sweep goes on. The tables (``tables``:
table.csv, table.md, summary.md) and figures (``figures``) are written from the case files.
The sub-command is :mod:`tactile_nlp.commands.sweep`. Units: mm and rad.
"""

from tactile_nlp.sweep.case_identity import case_settings
from tactile_nlp.sweep.figures import write_figures
from tactile_nlp.sweep.runner import Scheduler, run_sweep
from tactile_nlp.sweep.spec import Case, Sweep, load_sweep, sweep_from_dict
from tactile_nlp.sweep.store import CASE_FIGURES, SweepStore, log_key, settings_match
from tactile_nlp.sweep.tables import Column, all_columns, collect_rows, write_tables
from tactile_nlp.sweep.worker import run_case, simulate_to_cache

_settings_match = settings_match  # the single-module sweep's name for it

__all__ = [
    "CASE_FIGURES",
    "all_columns",
    "Case",
    "Column",
    "Scheduler",
    "Sweep",
    "SweepStore",
    "case_settings",
    "collect_rows",
    "load_sweep",
    "log_key",
    "run_case",
    "run_sweep",
    "settings_match",
    "simulate_to_cache",
    "sweep_from_dict",
    "write_figures",
    "write_tables",
]
