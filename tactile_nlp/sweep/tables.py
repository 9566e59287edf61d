"""A sweep's tables: ``table.csv`` and ``table.md`` (one row per case) and ``summary.md``
(mean ± std over the seeds).

Every column is declared once: the columns read from a case's result are
:data:`tactile_nlp.base.record.COLUMNS` (a new result column is one entry there); the columns of
the case itself (id, experiment, formulation, status, paper values, error) are
:data:`CASE_COLUMNS` and :data:`CASE_TAIL` here. The rows, the CSV, table.md and
summary.md all read :func:`all_columns`. The sweep's own matrix keys (all but the
formulation) get a column each, after ``experiment``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tactile_nlp.base import record
from tactile_nlp.base.fileio import write_text_atomic
from tactile_nlp.estimate import loose_outline
from tactile_nlp.sweep.spec import SEED_KEYS, Case, Sweep, short_key
from tactile_nlp.sweep.store import SweepStore


@dataclass(frozen=True)
class CaseOutcome:
    """What the output folder holds for one case."""

    case: Case
    result: record.Result | None  # result.json, when it holds this case's settings
    failure: dict | None  # failed.json, likewise, when there is no result
    paper: dict[str, float]  # the sweep file's paper values for the case's experiment


def cell(v: Any) -> str:
    """A value as table.md and summary.md show it (3 significant digits, yes/no)."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0:
            return "0"
        return f"{v:.3g}" if abs(v) >= 1e-3 and abs(v) < 1e5 else f"{v:.2e}"
    return str(v)


@dataclass(frozen=True)
class Column:
    """One column of the sweep's tables."""

    name: str  # the row's key and the table.csv header
    header: str  # the table.md header ("": not in table.md)
    value: Callable[[CaseOutcome], Any]  # the value, from the case and its files
    # summary.md: "mean" (mean ± std over successful cases), "first", "count" (the group's
    # cases where it is true)
    summary: str = ""
    paper: bool = False  # a paper value: the column is left out when the sweep has none
    fmt: Callable[[Any], str] = cell  # its text in table.md and summary.md


def _from_record(c: record.Column) -> Column:
    """A sweep column of a result-record column (empty for a case without a result)."""
    return Column(c.name, c.header, lambda o: None if o.result is None else c.get(o.result),
                  summary=c.summary)


def _paper(key: str) -> Callable[[CaseOutcome], Any]:
    return lambda o: o.paper.get(key)


def _status(o: CaseOutcome) -> str:
    if o.result is not None:
        return o.result.status
    return "error" if o.failure is not None else "pending"


def _failed(o: CaseOutcome) -> bool:
    return o.result is None or not o.result.success


def _loose_outline(o: CaseOutcome) -> bool | None:
    """Whether the case's estimate got `solve`'s loose-outline warning
    (:mod:`tactile_nlp.estimate.loose_outline`; None where the check was not made: no
    result, mode P (the outline known), or no posterior to read)."""
    if o.result is None or o.result.mode != "PS":
        return None
    u = o.result.uncertainty
    if loose_outline.warned(o.result.warnings):
        return True
    if u is None or loose_outline.outline_sd_mm(u.shape_normal_std) is None:
        return None
    return False


def _error(o: CaseOutcome) -> str:
    if o.result is not None:
        return "" if o.result.success else "; ".join(o.result.warnings)
    return "" if o.failure is None else o.failure.get("error", "")


MATRIX_AFTER = "experiment"  # the sweep's matrix columns follow this one
CASE_COLUMNS = (
    Column("case_id", "", lambda o: o.case.case_id),
    Column("experiment", "experiment", lambda o: o.case.experiment),
    Column("formulation", "formulation", lambda o: o.case.problem.estimation.motion),
)
CASE_TAIL = (
    Column("status", "status", _status),
    Column("failed", "failed", _failed),
    Column("loose_outline", "loose outline", _loose_outline, summary="count"),
    Column("paper_G_mm", "paper G (mm)", _paper("G_mm"), summary="first", paper=True),
    Column("paper_resnorm", "paper Resnorm", _paper("resnorm"), paper=True),
    Column("paper_time_s", "paper time (s)", _paper("time_s"), paper=True),
    Column("error", "", _error),
)


def all_columns() -> tuple[Column, ...]:
    """Every column: the case's, the result record's (:data:`tactile_nlp.base.record.COLUMNS`,
    read at call time), then status, paper values and the error."""
    return (*CASE_COLUMNS, *(_from_record(c) for c in record.COLUMNS), *CASE_TAIL)


def _matrix_column(key: str) -> Column:
    name = short_key(key)
    return Column(name, name, lambda o: o.case.matrix[key])


def columns(sweep: Sweep) -> list[Column]:
    """The sweep's columns in table order (paper columns only if the sweep has values)."""
    cols: list[Column] = []
    for c in all_columns():
        if c.paper and not sweep.paper:
            continue
        cols.append(c)
        if c.name == MATRIX_AFTER:
            cols += [_matrix_column(k) for k in sweep.column_keys()]
    return cols


def collect_rows(sweep: Sweep, out: Path) -> list[dict[str, Any]]:
    """One row per case, from the files under OUT/cases (pending cases included)."""
    store = SweepStore(out)
    cols = columns(sweep)
    rows = []
    for c in sweep.cases:
        stored = store.result(c)
        result = None if stored is None else record.Result.from_dict(stored)
        o = CaseOutcome(c, result, None if result is not None else store.failure(c),
                        sweep.paper.get(c.experiment, {}))
        row = {col.name: col.value(o) for col in cols}
        row["x_values"] = {k: _get_path(c.settings, k) for k in sweep.figure_x_keys()}
        rows.append(row)
    return rows


def _get_path(d: dict, key: str) -> Any:
    node: Any = d
    for k in key.split("."):
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


def write_tables(sweep: Sweep, out: Path, rows: list[dict]) -> list[Path]:
    """OUT/table.csv, OUT/table.md (one row per case) and OUT/summary.md (over seeds)."""
    cols = columns(sweep)
    csv_path, md_path, sum_path = out / "table.csv", out / "table.md", out / "summary.md"
    write_text_atomic(csv_path, _csv_text(cols, rows))
    write_text_atomic(md_path, _table_md(sweep, cols, rows))
    write_text_atomic(sum_path, _summary_md(sweep, cols, rows))
    return [csv_path, md_path, sum_path]


def _csv_text(cols: list[Column], rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c.name for c in cols])
    for r in rows:
        w.writerow(["" if r.get(c.name) is None else r.get(c.name) for c in cols])
    return buf.getvalue()


def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _table_md(sweep: Sweep, cols: list[Column], rows: list[dict]) -> str:
    md_cols = [c for c in cols if c.header]
    lines = [
        f"# {Path(sweep.source).name}: one row per case",
        "",
        "G: the paper's metric (Eq. 10, mm); Resnorm: final cost; time: build + guess + "
        "IPOPT wall time of the case (the shared, cached log simulation is excluded); "
        "IPOPT it: iterations summed over the case's solves (every stage; `solve`'s last "
        "line gives the result's own); failed: raised, or no success (IPOPT did not "
        "converge, or a check failed: `solve`'s exit 3); loose outline: the estimate got "
        "`solve`'s warning that the log does not pin down the outline (its posterior sd "
        "along the normals; empty where not checked: mode P, no posterior).",
        "",
        _md_row([c.header for c in md_cols]),
        "|" + "|".join("---" for _ in md_cols) + "|",
    ]
    lines += [_md_row([c.fmt(r.get(c.name)) for c in md_cols]) for r in rows]
    errs = [r for r in rows if r.get("error")]
    if errs:
        lines += ["", "Errors:", ""] + [f"- {r['case_id']}: {r['error']}" for r in errs]
    return "\n".join(lines) + "\n"


def group_rows(sweep: Sweep, rows: list[dict]) -> dict[tuple, list[dict]]:
    """Rows grouped by everything but the seed-like matrix keys."""
    keys = [
        "experiment",
        *[short_key(k) for k in sweep.column_keys() if k not in SEED_KEYS],
        "formulation",
    ]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple((k, r.get(k)) for k in keys), []).append(r)
    return groups


def mean_std(vals: list[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for a single value)."""
    m = sum(vals) / len(vals)
    s = math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else 0.0
    return m, s


def _summary_md(sweep: Sweep, cols: list[Column], rows: list[dict]) -> str:
    groups = group_rows(sweep, rows)
    gkeys = [k for k, _ in next(iter(groups))] if groups else []
    means = [c for c in cols if c.summary == "mean"]
    firsts = [c for c in cols if c.summary == "first"]
    counts = [c for c in cols if c.summary == "count"]
    heads = [*gkeys, "n ok / n", *(f"{c.header} mean ± std" for c in means),
             *(c.header for c in firsts), *(f"n {c.header}" for c in counts)]
    seeds = [k for k in sweep.matrix_keys if k in SEED_KEYS]
    title, how = (
        (f"aggregated over {', '.join(seeds)}",
         "Mean ± sample std over the successful cases of each group (n ok).") if seeds else
        ("one case a group (no seed axis)",
         f"The matrix has no seed axis ({', '.join(SEED_KEYS)}), so each group is one case: "
         "the mean is its value and the std 0 (a successful case), or empty."))
    if counts:
        how += " " + "; ".join(f"n {c.header}: the group's cases with it" for c in counts) + "."
    lines = [
        f"# {Path(sweep.source).name}: {title}",
        "",
        how,
        "",
        _md_row(heads),
        "|" + "|".join("---" for _ in heads) + "|",
    ]
    for g, rs in groups.items():
        ok = [r for r in rs if not r["failed"] and r["G_mm"] is not None]
        cells = [cell(v) for _, v in g] + [f"{len(ok)} / {len(rs)}"]
        for c in means:
            if ok:
                m, s = mean_std([float(r[c.name]) for r in ok])
                cells.append(f"{c.fmt(m)} ± {c.fmt(s)}")
            else:
                cells.append("")
        cells += [c.fmt(rs[0].get(c.name)) for c in firsts]
        cells += [str(sum(r.get(c.name) is True for r in rs)) for c in counts]
        lines.append(_md_row(cells))
    return "\n".join(lines) + "\n"
