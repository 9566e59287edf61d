"""``tactile-nlp export``: the problem's NLP as CasADi-generated C, compiled with its IPOPT
driver (tactile_nlp.export.codegen)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tactile_nlp.base.fileio import check_output_dir
from tactile_nlp.commands.common import (
    EXIT_NOT_CONVERGED,
    add_out_arg,
    add_problem_args,
    say_failure,
)
from tactile_nlp.export.codegen import DEFAULT_OPT, DRIVER, LIBRARY, export, find_compiler


def cmd_export(args: argparse.Namespace) -> int:
    from tactile_nlp.config.problem import load_problem

    problem = load_problem(args.problem, args.overrides)
    check_output_dir(args.out)
    if not args.inputs_only:
        find_compiler()  # fail before the (possibly long) reference solve
    print(f"{problem.name}: solving in Python, generating C code into {args.out} ...",
          file=sys.stderr, flush=True)
    m = export(problem, args.out, args.opt, compile_code=not args.inputs_only)
    t = m["time_s"]
    compiled = (f", compiled in {t['library_s']:.1f} s (library) + {t['driver_s']:.1f} s "
                f"(driver) with {m['opt']}" if "library_s" in t else " (not compiled)")
    print(f"{m['source']['file']}: {m['source']['bytes']} bytes, {m['source']['lines']} lines, "
          f"generated in {t['generate']:.2f} s{compiled}", file=sys.stderr)
    for name in ("manifest.json", "Makefile", "README.md", LIBRARY, DRIVER):
        if (args.out / name).exists():
            print(args.out / name)
    ref = m["reference"]
    w = ref["solve"]
    print(f"{problem.name}: the exported NLP and reference/ are the last solve of the problem "
          f"{w['problem']}: {w['as_solve']}", file=sys.stderr)
    if not ref["success"]:  # as `solve` of the same problem: exit 3, and why
        say_failure(f"the reference solve in Python: {ref['failure']} (the export is "
                    f"written; its C program reproduces that solve, and its exit code "
                    "says only whether IPOPT converged)")
        return EXIT_NOT_CONVERGED
    return 0


def register(subparsers: Any) -> None:
    """Add the ``export`` sub-command."""
    p = subparsers.add_parser(
        "export", help="generate, compile and document C code of the problem's NLP",
        description="Generate the CasADi C code of the problem's NLP (f, grad f, g, jac g, "
        "Hessian), compile it into OUT/libtactile_nlp.so and the IPOPT driver OUT/tactile_solve, "
        "and write the inputs of the problem's log, a Makefile, README.md and manifest.json.",
    )
    add_problem_args(p)
    add_out_arg(p)
    p.add_argument("--opt", default=DEFAULT_OPT,
                   help=f"optimisation flags, e.g. --opt=-O2 (default {DEFAULT_OPT})")
    p.add_argument("--inputs-only", action="store_true",
                   help="write code and inputs, do not compile")
    p.set_defaults(func=cmd_export)
