"""Hostile input against the command line (issue 17): generated bad values of every number
in the schema, undecodable and mangled files, polygons the model cannot handle, output
folders that cannot be written, bad options and damaged exports.

Each case asserts the exit code (2 for bad input, never 1), that no traceback escapes
(``main`` runs in this process: an exception would fail the test) and that a finished
earlier result in ``--out`` is still there, byte for byte. Cases are generated from the
schema and from a seeded random generator (seed ``SEED``: a failure reproduces). The whole
file runs in well under a minute: most inputs are refused before any simulation, and the
few that run are tiny solves.
"""

from __future__ import annotations

import errno
import json
import math
import random
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, get_args

import numpy as np
import pytest

from tactile_nlp.base import fileio
from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT
from tactile_nlp.config.problem import Problem, load_problem
from tactile_nlp.config.schema import _section_of, keys_of
from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.data.contact_log import save_csv

SEED = 17
ROOT = Path(__file__).resolve().parents[1]
SQUARE = ROOT / "problems" / "square.yaml"
ELLIPSE = ROOT / "problems" / "ellipse.yaml"
TINY_P = ["data.simulate.steps=600", "estimation.subsample=10", "estimation.mode=P",
          "estimation.solver.max_iter=30"]


def _leaves(cls: type = Problem, prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, Any, Any]]:
    """(key path, type, Setting) of every value key of the schema."""
    for f, tp, s in keys_of(cls):
        sub = _section_of(tp)
        if sub is not None:
            yield from _leaves(sub, prefix + (f.name,))
        else:
            yield ".".join(prefix + (f.name,)), tp, s


def _numeric(tp: Any) -> type | None:
    """int or float when the key holds one number (also ``X | None``, ``float | 'auto'``)."""
    if tp in (int, float):
        return tp
    kinds = [a for a in get_args(tp) if a in (int, float)]
    return kinds[0] if kinds else None


NUMBERS = [(path, _numeric(tp), s) for path, tp, s in _leaves() if _numeric(tp) is not None]


def _base(path: str) -> Path:
    return ELLIPSE if path.startswith("object.ellipse") else SQUARE


@pytest.fixture
def earlier(tmp_path: Path) -> Callable[[], dict[str, bytes]]:
    """``earlier()``: fill tmp_path/out with a finished earlier solve's files; returns the
    snapshot that every refused input must leave as it is."""
    out = tmp_path / "out"

    def make() -> dict[str, bytes]:
        out.mkdir(exist_ok=True)
        (out / "result.json").write_text(json.dumps({"status": "Solve_Succeeded", "G_mm": 0.04}))
        (out / "poses.csv").write_text("knot,t,x,y,theta\n0,0,0,0,0\n")
        (out / "estimate.png").write_bytes(b"\x89PNG earlier figure")
        return snapshot(out)

    return make


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def refused(capsys: pytest.CaptureFixture[str], argv: list[str], *needles: str) -> str:
    """Run the CLI: exit 2, no traceback, every needle in the message; returns stderr."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "Traceback" not in err and "error: " in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


# --------------------------------------------------------------------------------------------
# Every number of the schema
# --------------------------------------------------------------------------------------------


def test_every_number_has_an_upper_bound() -> None:
    """No key takes 1e300: each number has an upper bound (or a check that bounds it)."""
    unbounded = [p for p, _, s in NUMBERS if s.le is None and s.lt is None and s.check is None]
    assert unbounded == []
    tuples = [p for p, tp, s in _leaves() if "tuple" in str(tp) and s.check is None]
    assert tuples == ["data.simulate.gaps"]  # bounded by the rule: within the steps


HOSTILE = [".nan", ".inf", "-.inf", "1e300", "-1e300", str(10**30), "ten", "true", "[1]", "{}"]


@pytest.mark.parametrize(("path", "kind", "s"), NUMBERS, ids=[p for p, _, _ in NUMBERS])
def test_hostile_numbers_are_refused_naming_the_key_and_bound(path: str, kind: type,
                                                              s: Any) -> None:
    values = list(HOSTILE)
    if s.le is not None:
        values.append(str(s.le + 1) if kind is int else repr(s.le * (1 + 1e-9) + 1e-12))
    if s.ge is not None:
        values.append(str(s.ge - 1) if kind is int else repr(s.ge - 1e-9 * max(1, s.ge)))
    if s.gt is not None:
        values.append(repr(kind(s.gt)))
    if s.lt is not None:
        values.append(repr(kind(s.lt)))
    for v in values:
        with pytest.raises(ProblemError) as e:
            load_problem(_base(path), [f"{path}={v}"])
        msg = str(e.value)
        assert f": {path}" in msg, (v, msg)
        if v in ("1e300", str(10**30)) and s.le is not None:
            assert f"<= {_bound(s.le)}" in msg, (v, msg)  # the bound is in the message


def _bound(b: float) -> str:
    from tactile_nlp.config.schema import number_text

    return number_text(b)


def test_hostile_entries_of_lists_are_refused_naming_the_entry() -> None:
    cases = {
        "data.simulate.initial_pose=[1e300, 0, 0]": "data.simulate.initial_pose[0]",
        "data.simulate.initial_pose=[0, 0, .nan]": "data.simulate.initial_pose",
        "data.simulate.start=[0, 1e9]": "data.simulate.start[1]",
        "estimation.initial_guess.pose=[0, -1e300, 0]": "estimation.initial_guess.pose[1]",
        "estimation.c_bounds_scale=[0.5, 1e300]": "estimation.c_bounds_scale",
        "object.polygon=[[0, 0], [1e300, 0], [0, 1]]": "object.polygon[1][0]",
        "data.simulate.gaps=[[0, 1e9]]": "data.simulate.gaps",
        "estimation.solver.ipopt.tol=.nan": "estimation.solver.ipopt.tol",
        "estimation.solver.ipopt.foo_bar=3": "estimation.solver.ipopt.foo_bar",
        "estimation.solver.ipopt.mu_strategy=sideways": "estimation.solver.ipopt.mu_strategy",
        "estimation.solver.ipopt.max_iter=-5": "estimation.solver.ipopt.max_iter",
        "estimation.solver.linear_solver=ma57": "estimation.solver.linear_solver",
    }
    for override, key in cases.items():
        with pytest.raises(ProblemError) as e:
            load_problem(SQUARE, [override])
        assert f": {key}" in str(e.value), (override, str(e.value))


def test_random_mutations_load_or_name_a_key() -> None:
    """300 problems with 1 to 4 keys set to values drawn from hostile and ordinary ones:
    each loads, or is refused with a ProblemError naming one of the keys set."""
    rng = random.Random(SEED)
    pool = HOSTILE + ["0", "1", "-1", "2", "0.5", "25", "1e-9", "null", "[]", "PS", "auto"]
    for _ in range(300):
        picked = rng.sample(NUMBERS, rng.randint(1, 4))
        overrides = [f"{p}={rng.choice(pool)}" for p, _, _ in picked]
        try:
            load_problem(SQUARE, overrides)
        except ProblemError as exc:
            named = [p for p, _, _ in picked if p in str(exc) or p.rsplit(".", 1)[0] in str(exc)]
            assert named or "give exactly one of" in str(exc), (overrides, str(exc))


# The plausible extremes that are accepted must run: a few at their upper bound, end to end
AT_BOUND = ["probe.radius=50", "friction.mu_c=2", "friction.mu_s=2", "object.pressure_c_scale=3",
            "data.simulate.noise.contact_mm=100", "data.simulate.noise.normal_deg=180",
            "data.simulate.noise.motion_pct=100", "data.simulate.noise.probe_mm=100",
            "data.simulate.outliers.fraction=0.99", "data.simulate.step_mm=10",
            "estimation.weights.D=1e9", "estimation.softmin.temperature_mm=100",
            "estimation.friction_mu_c=2", "estimation.probe_radius=500"]


@pytest.mark.parametrize("override", AT_BOUND)
def test_accepted_extremes_run_to_an_honest_exit(override: str, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["solve", str(SQUARE), "--out", str(tmp_path / "o"), "--no-plots"]
    for s in [*TINY_P, override]:
        argv += ["--set", s]
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2, 3) and "Traceback" not in err, err
    if code == EXIT_BAD_INPUT:  # the data contradict the model: said so, nothing written
        assert "error: " in err and not (tmp_path / "o").exists()
        return
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result["success"] == (code == 0)
    assert result["G_mm"] is None or math.isfinite(result["G_mm"])


# --------------------------------------------------------------------------------------------
# Files that are not what they should be
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def good_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny simulated square log (600 rows, with the true poses) as CSV."""
    from tactile_nlp.estimate.pipeline import load_data

    log, _, _ = load_data(load_problem(SQUARE, ["data.simulate.steps=600"]))
    path = tmp_path_factory.mktemp("log") / "good.csv"
    save_csv(log, path)
    return path


def _problem_for(folder: Path, log_name: str, mode: str = "P", subsample: int = 10) -> Path:
    path = folder / "p.yaml"
    path.write_text("object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
                    f"data: {{log: {log_name}}}\nestimation: {{mode: {mode}, subsample: "
                    f"{subsample}, solver: {{max_iter: 30}}}}\n")
    return path


YAML_BYTES = {
    "binary": bytes(range(256)) * 4,
    "latin-1": "name: Stoß\nprobe: {radius: 5}\n".encode("latin-1"),
    "utf-16": "name: x\n".encode("utf-16"),
    "nul in text": b"name: x\x00\n",
    "control character": b"name: \x07x\n",
    "truncated mapping": b"probe: {radius: 5\n",
    "a list": b"- 1\n- 2\n",
    "empty": b"",
    "duplicate key": b"probe: {radius: 5}\nprobe: {radius: 6}\n",
    "tab indentation": b"probe:\n\tradius: 5\n",
}


@pytest.mark.parametrize("kind", YAML_BYTES)
def test_undecodable_or_malformed_problem_files_exit_2(kind, tmp_path, capsys, earlier):
    before = earlier()
    path = tmp_path / "bad.yaml"
    path.write_bytes(YAML_BYTES[kind])
    for command in ("solve", "simulate", "export"):
        refused(capsys, [command, path, "--out", tmp_path / "out"], str(path))
    refused(capsys, ["sweep", path, "--out", tmp_path / "out"], str(path))
    assert snapshot(tmp_path / "out") == before


def test_a_bom_is_accepted_in_the_problem_and_the_log(tmp_path, good_log, capsys):
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + good_log.read_bytes())
    yaml_path = _problem_for(tmp_path, "bom.csv")
    yaml_path.write_bytes(b"\xef\xbb\xbf" + yaml_path.read_bytes())
    assert main(["solve", str(yaml_path), "--out", str(tmp_path / "o"), "--no-plots"]) in (0, 3)
    assert "Traceback" not in capsys.readouterr().err


def _csv_variants(text: str) -> dict[str, tuple[bytes, list[str]]]:
    """Mangled copies of a good log CSV: name -> (bytes, what the message must say)."""
    lines = text.splitlines()
    header, rows = lines[0], lines[1:]
    cols = header.split(",")

    def with_cell(r: int, c: str, value: str) -> str:
        cells = rows[r].split(",")
        cells[cols.index(c)] = value
        return "\n".join([header, *rows[:r], ",".join(cells), *rows[r + 1:]]) + "\n"

    def enc(s: str) -> bytes:
        return s.encode()

    same = ",".join(rows[0].split(","))
    return {
        "binary": (bytes(range(256)) * 8, ["NUL byte"]),
        "latin-1": (("# Messung Stoß\n" + text).encode("latin-1"), ["not UTF-8", "line 1"]),
        "utf-16": (text[:2000].encode("utf-16"), ["NUL byte"]),
        "truncated mid-row": (enc(text[: len(text) // 2]), ["data row", "expected"]),
        "missing column": (enc("\n".join(ln.rsplit(",", 1)[0] for ln in lines) + "\n"),
                           ["true pose columns partially present"]),
        "nan t": (enc(with_cell(5, "t", "nan")), ["data row 5", "non-finite value nan"]),
        "inf probe": (enc(with_cell(7, "probe_x", "inf")), ["data row 7", "inf"]),
        "1e400 contact": (enc(with_cell(3, "contact_y", "1e400")), ["data row 3", "inf"]),
        "word": (enc(with_cell(9, "normal_y", "north")), ["data row 9", "'north'"]),
        "t backwards": (enc(with_cell(10, "t", "0")), ["data row 10", "strictly increasing"]),
        "long normal": (enc(with_cell(4, "normal_x", "3")), ["data row 4", "unit vector"]),
        "half a contact": (enc(with_cell(6, "contact_x", "")), ["data row 6", "empty"]),
        "extra field": (enc(text.replace(rows[2], rows[2] + ",1", 1)), ["data row 2", "fields"]),
        "inline comment": (enc(text.replace(rows[2], rows[2] + " # note", 1)),
                           ["data row 2", "cannot parse"]),
        "header only": (enc(header + "\n"), ["at least 2 data rows"]),
        "empty": (b"", ["no header line"]),
        "2 rows": (enc("\n".join(lines[:3]) + "\n"), ["2 rows", "needs at least 2"]),
        "3 rows": (enc("\n".join(lines[:4]) + "\n"), ["3 rows", "needs at least 2"]),
        "all rows identical": (enc("\n".join([header] + [
            ",".join([str(i), *same.split(",")[1:]]) for i in range(100)]) + "\n"),
            ["contacts do not vary"]),
        "no row in contact": (enc(header + ",in_contact\n" + "\n".join(
            r + ",0" for r in rows) + "\n"), ["need at least 2 rows in contact"]),
    }


CSV_KINDS = ["binary", "latin-1", "utf-16", "truncated mid-row", "missing column", "nan t",
             "inf probe", "1e400 contact", "word", "t backwards", "long normal",
             "half a contact", "extra field", "inline comment", "header only", "empty",
             "2 rows", "3 rows", "all rows identical", "no row in contact"]


@pytest.fixture(scope="module")
def csv_variants(good_log: Path) -> dict[str, tuple[bytes, list[str]]]:
    variants = _csv_variants(good_log.read_text())
    assert list(variants) == CSV_KINDS
    return variants


@pytest.mark.parametrize("kind", CSV_KINDS)
def test_mangled_logs_exit_2_naming_the_file_and_row(kind, csv_variants, tmp_path, capsys,
                                                     earlier):
    before = earlier()
    data, needles = csv_variants[kind]
    (tmp_path / "log.csv").write_bytes(data)
    problem = _problem_for(tmp_path, "log.csv")
    err = refused(capsys, ["solve", problem, "--out", tmp_path / "out"], *needles)
    assert "np.float64" not in err  # numbers as numbers, not as their repr
    assert snapshot(tmp_path / "out") == before


def test_a_log_that_is_a_folder_or_missing_exits_2(tmp_path, capsys):
    (tmp_path / "folder.csv").mkdir()
    refused(capsys, ["solve", _problem_for(tmp_path, "folder.csv"), "--out", tmp_path / "o"],
            "folder.csv")
    refused(capsys, ["solve", _problem_for(tmp_path, "nowhere.csv"), "--out", tmp_path / "o"],
            "nowhere.csv")
    refused(capsys, ["solve", tmp_path / "nowhere.yaml", "--out", tmp_path / "o"],
            "nowhere.yaml")


# --------------------------------------------------------------------------------------------
# Polygons
# --------------------------------------------------------------------------------------------

POLYGONS = {
    "L shape": ([[0, 0], [100, 0], [100, 40], [40, 40], [40, 100], [0, 100]], "not convex"),
    "U shape": ([[0, 0], [90, 0], [90, 90], [60, 90], [60, 30], [30, 30], [30, 90], [0, 90]],
                "not convex"),
    "repeated non-adjacent vertex": ([[0, 0], [100, 0], [50, 50], [100, 100], [0, 100],
                                      [50, 50]], "repeats vertex [2]"),
    "repeated adjacent vertex": ([[0, 0], [100, 0], [100, 0], [0, 100]], "repeats the previous"),
    "closed polygon": ([[0, 0], [100, 0], [0, 100], [0, 0]], "repeats the previous"),
    "symmetric bow-tie": ([[0, 0], [100, 100], [100, 0], [0, 100]], "crosses or touches"),
    "asymmetric bow-tie": ([[0, 0], [100, 60], [100, 0], [0, 80]], "crosses or touches"),
    "spike": ([[0, 0], [100, 0], [100, 100], [100, 50], [0, 100]], "crosses or touches"),
    "collinear": ([[0, 0], [50, 0], [100, 0]], "zero area"),
    "clockwise": ([[0, 0], [0, 100], [100, 100], [100, 0]], "clockwise"),
    "two vertices": ([[0, 0], [100, 0]], ">= 3 vertices"),
    "far away": ([[0, 0], [1e5, 0], [0, 100]], "<= 10000"),
    "too many vertices": ([[math.cos(a), math.sin(a)] for a in np.linspace(0, 6.28, 4100,
                                                                          endpoint=False)],
                          "at most 4096"),
}


@pytest.mark.parametrize("name", POLYGONS)
def test_polygons_the_model_cannot_handle_are_refused(name, tmp_path, capsys, earlier):
    """The issue: an L shape (exit 0, G 43 mm), a repeated non-adjacent vertex (exit 0,
    G 116 mm) and an asymmetric bow-tie (exit 3) were solved."""
    before = earlier()
    polygon, why = POLYGONS[name]
    refused(capsys, ["solve", SQUARE, "--out", tmp_path / "out", "--set",
                     f"object.polygon={json.dumps(polygon)}"], "object.polygon", why)
    assert snapshot(tmp_path / "out") == before


def _convex_ccw(v: np.ndarray) -> bool:
    """Independent oracle: every turn to the left and the turns adding up to one
    revolution (a convex, counter-clockwise, simple polygon)."""
    edges = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(*edges.T) < 1e-9):
        return False
    heading = np.arctan2(edges[:, 1], edges[:, 0])
    turn = (np.diff(np.r_[heading, heading[0]]) + np.pi) % (2 * np.pi) - np.pi
    return bool(np.all(turn > 1e-9) and abs(turn.sum() - 2 * np.pi) < 1e-6)


def test_random_polygons_are_accepted_exactly_when_convex() -> None:
    rng = np.random.default_rng(SEED)
    accepted = 0
    for _ in range(300):
        n = int(rng.integers(3, 9))
        if rng.random() < 0.5:  # points on a circle, in order: convex
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            v = np.round(np.column_stack([60 * np.cos(ang), 40 * np.sin(ang)]), 3)
        else:  # random points in random order: mostly neither simple nor convex
            v = np.round(rng.uniform(-50, 50, (n, 2)), 3)
        try:
            load_problem(SQUARE, [f"object.polygon={json.dumps(v.tolist())}"])
            ok = True
        except ProblemError as exc:
            assert "object.polygon" in str(exc)
            ok = False
        assert ok == _convex_ccw(v), v.tolist()
        accepted += ok
    assert 100 < accepted < 200  # both kinds were tried


# --------------------------------------------------------------------------------------------
# Output folders
# --------------------------------------------------------------------------------------------


def _not_writable(errno_code: int) -> Callable[[Path], None]:
    def fail(folder: Path) -> None:
        raise OSError(errno_code, "simulated", str(folder))

    return fail


def _commands(tmp_path: Path, out: Path) -> dict[str, list[Any]]:
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"base: {SQUARE}\nmatrix: {{data.simulate.steps: [600], "
                     "estimation.subsample: [10]}\n")
    tiny = [x for s in TINY_P for x in ("--set", s)]
    return {
        "simulate": ["simulate", SQUARE, "--out", out, *tiny],
        "solve": ["solve", SQUARE, "--out", out, *tiny],
        "sweep": ["sweep", sweep, "--out", out],
        "export": ["export", SQUARE, "--out", out, "--inputs-only", *tiny],
        "bench": ["bench", "--T", "400", "--N", "8", "--motion", "hard", "--out", out],
    }


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any simulation, log loading, sweep or benchmark fails the test: an output folder
    must be refused before the work (the issue: after the solve, so the work was lost)."""
    from tactile_nlp.bench import runner as bench
    from tactile_nlp.commands import sweep as sweep_cli
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.export import codegen

    def fail(*a: Any, **k: Any) -> None:
        pytest.fail("the work started before --out was checked")

    for module, name in ((pipeline, "load_data"), (codegen, "load_data"),
                         (sweep_cli, "run_sweep"), (bench, "simulate_once")):
        monkeypatch.setattr(module, name, fail)
    import tactile_nlp.cli  # noqa: F401 - cmd_simulate/cmd_solve import load_data late


@pytest.mark.parametrize("command", ["simulate", "solve", "sweep", "export", "bench"])
@pytest.mark.parametrize("where", ["a file", "under a file", "not writable",
                                   "read-only file system"])
def test_an_out_that_cannot_be_written_is_refused_first(command, where, tmp_path, capsys,
                                                        monkeypatch, no_work):
    taken = tmp_path / "taken"
    taken.write_text("x")
    out = {"a file": taken, "under a file": taken / "sub"}.get(where, tmp_path / "new" / "o")
    if where == "not writable":
        monkeypatch.setattr(fileio, "_create_probe_file", _not_writable(errno.EACCES))
        why = "permission denied"
    elif where == "read-only file system":
        monkeypatch.setattr(fileio, "_create_probe_file", _not_writable(errno.EROFS))
        why = "read-only file system"
    else:
        why = "is a file"
    refused(capsys, _commands(tmp_path, out)[command], f"--out {out}:", why)
    assert taken.read_text() == "x"


def test_two_solves_into_one_folder_leave_only_the_second_ones_files(tmp_path, capsys):
    """The issue: solving again with --no-plots left the old PNGs beside the new result."""
    out = tmp_path / "out"
    argv = ["solve", str(SQUARE), "--out", str(out)] + [x for s in TINY_P for x in ("--set", s)]
    assert main(argv) in (0, 3)
    assert {"estimate.png", "instants.png", "initial_guess.png"} <= set(snapshot(out))
    first = json.loads((out / "result.json").read_text())
    assert main([*argv, "--no-plots", "--set", "estimation.weights.D=5"]) in (0, 3)
    assert sorted(snapshot(out)) == sorted([fileio.WRITTEN, "poses.csv", "result.json"])
    assert json.loads((out / "result.json").read_text())["cost"] != first["cost"]
    capsys.readouterr()


# --------------------------------------------------------------------------------------------
# Options, exports
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["sweep", "x.yaml", "--out", "o", "--workers", "-1"],
    ["sweep", "x.yaml", "--out", "o", "--workers", "0"],
    ["sweep", "x.yaml", "--out", "o", "--workers", "100000"],
    ["sweep", "x.yaml", "--out", "o", "--workers", "two"],
    ["bench", "--T", "-400"],
    ["bench", "--threads", "0"],
    ["solve", "x.yaml"],
    ["solve", "x.yaml", "--out", "o", "--set", "no-equals-sign"],
])
def test_bad_options_exit_2_with_a_message(argv, capsys) -> None:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: usage and message, exit 2
        code = exc.code
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT and "Traceback" not in err and err.strip(), err


@pytest.fixture
def fake_export(tmp_path: Path) -> Path:
    """An export folder whose library is a real ELF shared library (one of casadi's)."""
    import casadi

    folder = tmp_path / "export"
    folder.mkdir()
    lib = sorted(Path(casadi.__file__).parent.glob("libcasadi_nlpsol_ipopt.so*"))
    if not lib or not sys.platform.startswith("linux"):
        pytest.skip("needs casadi's ipopt plugin library (Linux)")
    shutil.copy(lib[0], folder / "libtactile_nlp.so")
    (folder / "manifest.json").write_text(json.dumps(
        {"version": 1, "structure": {}, "sizes": {}, "library": "libtactile_nlp.so"}))
    return folder


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 3 // 4])


EXPORT_DAMAGE: dict[str, tuple[Callable[[Path], None], str]] = {
    "manifest not JSON": (lambda f: (f / "manifest.json").write_text('{"version": 1, "stru'),
                          "not a readable manifest"),
    "manifest binary": (lambda f: (f / "manifest.json").write_bytes(bytes(range(256))),
                        "not a readable manifest"),
    "manifest a list": (lambda f: (f / "manifest.json").write_text("[1, 2]"),
                        "manifest version"),
    "manifest without structure": (lambda f: (f / "manifest.json").write_text(
        '{"version": 1, "sizes": {}}'), "structure"),
    "no manifest": (lambda f: (f / "manifest.json").unlink(), "no manifest.json"),
    "library truncated": (lambda f: _truncate(f / "libtactile_nlp.so"), "truncated"),
    "library not a library": (lambda f: (f / "libtactile_nlp.so").write_bytes(b"\0" * 4096),
                              "no ELF header"),
    "library missing": (lambda f: (f / "libtactile_nlp.so").unlink(), "missing"),
}


@pytest.mark.parametrize("damage", EXPORT_DAMAGE)
def test_a_damaged_export_is_refused_before_the_solve(damage, fake_export, tmp_path, capsys,
                                                      earlier, monkeypatch):
    """The issue: a corrupt manifest gave a JSONDecodeError traceback, a truncated library a
    bus error (exit 135) with no message."""
    from tactile_nlp.estimate import pipeline

    monkeypatch.setattr(pipeline, "load_data", lambda *a: pytest.fail("the data were read"))
    before = earlier()
    hurt, why = EXPORT_DAMAGE[damage]
    hurt(fake_export)
    refused(capsys, ["solve", SQUARE, "--compiled", fake_export, "--out", tmp_path / "out"],
            str(fake_export), why)
    assert snapshot(tmp_path / "out") == before


def test_a_cc_that_does_not_exist_is_an_error(tmp_path, capsys, monkeypatch):
    """The issue: CC=/nonexistent/cc was silently ignored (cc used instead)."""
    from tactile_nlp.export import codegen

    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(codegen, "load_data", lambda *a: pytest.fail("solved first"))
    refused(capsys, ["export", SQUARE, "--out", tmp_path / "o"], "CC=/nonexistent/cc")
