"""``tactile-nlp export-tracker``: the online tracker's window functions as C, compiled with
the C tracker (tactile_nlp.export.tracker)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tactile_nlp.base.fileio import check_output_dir
from tactile_nlp.commands.common import add_out_arg, add_problem_args
from tactile_nlp.export.codegen import DEFAULT_OPT, find_compiler
from tactile_nlp.export.tracker import DRIVER, GENERATED, LIBRARY, export_tracker


def cmd_export_tracker(args: argparse.Namespace) -> int:
    from tactile_nlp.config.problem import load_problem

    problem = load_problem(args.problem, args.overrides)
    check_output_dir(args.out)  # before the tracker's run
    if not args.inputs_only:
        find_compiler()
    print(f"{problem.name}: running the Python tracker to its tracking phase, generating C "
          f"code into {args.out} ...", file=sys.stderr, flush=True)
    m = export_tracker(problem, args.out, args.opt, compile_code=not args.inputs_only)
    t = m["time_s"]
    compiled = (f", compiled in {t['library_s']:.1f} s + {t['driver_s']:.1f} s with {m['opt']}"
                if "library_s" in t else " (not compiled)")
    print(f"{GENERATED}.c: {m['source_bytes']} bytes, generated in {t['generate']:.2f} s"
          f"{compiled}; start at knot {m['start']['knot']}, {m['start']['samples_after']} "
          "samples to track", file=sys.stderr)
    stops = m.get("c_stops_at")
    if stops is not None:
        print(f"WARNING: the C program stops at samples.csv line {stops['line']} (t "
              f"{stops['t']:g} after {stops['after']:g}: {stops['why']}), which the exported "
              "window cannot take: it tracks the samples before it only (exit 2 there); "
              "reference/track.csv, from the Python tracker, goes on through it",
              file=sys.stderr)
    for name in ("manifest.json", "README.md", LIBRARY, DRIVER):
        if (args.out / name).exists():
            print(args.out / name)
    return 0


def register(subparsers: Any) -> None:
    """Add the ``export-tracker`` sub-command."""
    p = subparsers.add_parser(
        "export-tracker", help="generate and compile the online tracker as C",
        description="Generate the CasADi C code of the tracker's window functions, compile "
        "them and the C program OUT/tactile_track, and write the Python tracker's state at "
        "the start of its tracking phase (OUT/start), the rest of the log (OUT/samples.csv) "
        "and the Python tracker's updates on it (OUT/reference/track.csv).")
    add_problem_args(p)
    add_out_arg(p)
    p.add_argument("--opt", default=DEFAULT_OPT, help=f"optimisation flags (default {DEFAULT_OPT})")
    p.add_argument("--inputs-only", action="store_true", help="do not compile")
    p.set_defaults(func=cmd_export_tracker)

