"""What a new user meets first: the README's cheap commands run as written, the reference in
docs/cli.md is what the code gives, the help texts name every exit code, a solve reports its
progress in its own words (no CasADi lines), and a real outline's size is accepted."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.cli import main

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
RUN_MARK = "<!-- test: run -->"  # the README's blocks marked so are run by this test


def readme_blocks() -> list[str]:
    """The shell blocks of README.md that follow a RUN_MARK comment."""
    text = README.read_text(encoding="utf-8")
    pattern = re.escape(RUN_MARK) + r"\s*```(?:bash|sh|console)\n(.*?)```"
    return re.findall(pattern, text, flags=re.S)


def test_the_readme_marks_its_cheap_blocks():
    blocks = readme_blocks()
    assert len(blocks) >= 3, "README.md: mark the cheap shell blocks with " + RUN_MARK
    assert any("keys" in b for b in blocks) and any("--help" in b for b in blocks)


@pytest.mark.parametrize("index", range(len(readme_blocks())))
def test_a_readme_block_runs_as_written(index, tmp_path):
    """Each marked block as one bash script (``set -e``: every command must succeed) in a
    scratch folder holding a copy of problems/ (the README's paths are relative to a
    checkout), with ``tactile-nlp`` this checkout's CLI."""
    shutil.copytree(ROOT / "problems", tmp_path / "problems",
                    ignore=shutil.ignore_patterns("physics*"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    preamble = (f'set -euo pipefail\ntactile-nlp() {{ "{sys.executable}" -m tactile_nlp.cli '
                f'"$@"; }}\npython() {{ "{sys.executable}" "$@"; }}\n')
    script = tmp_path / "block.sh"
    script.write_text(preamble + readme_blocks()[index])
    done = subprocess.run(["bash", str(script)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, f"README block {index}:\n{done.stderr[-3000:]}"


def test_the_committed_reference_is_what_the_code_gives():
    from tactile_nlp.docs_reference import main as reference

    assert reference(["--check"]) == 0, "run: python -m tactile_nlp.docs_reference"


def test_help_names_every_exit_code_and_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    out = capsys.readouterr().out
    for code in ("0", "1", "2", "3", "130", "143"):
        assert re.search(rf"^\s+{code}\s", out, flags=re.M), code
    assert "--verbose" in out
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    assert "(default: 400,1000,2500,10000)" in " ".join(capsys.readouterr().out.split())


def test_library_lines_are_dropped_and_the_rest_kept():
    from tactile_nlp.base.stderr_filter import LibraryLineFilter

    out = io.StringIO()
    f = LibraryLineFilter(out)
    for piece in ("CasADi - ", "2026-12-24", " WARNING(\"KeyboardInterruptException\") ",
                  "[.../ipopt_nlp.cpp:114]", "\n", "interrupted by SIGINT", "\n", "Cas"):
        f.write(piece)
    f.write("e closed\n")
    f.close()
    assert out.getvalue() == "interrupted by SIGINT\nCase closed\n"
    assert len(f.dropped) == 1 and "KeyboardInterruptException" in f.dropped[0]


SHORT = ["--set", "data.simulate.steps=1500", "--set", "data.simulate.step_mm=0.4",
         "--set", "estimation.subsample=10", "--no-plots"]


def test_a_solve_reports_the_time_line_first_and_its_iterations(tmp_path, capsys, monkeypatch):
    """With a line due at every iteration: IPOPT iterations with cost, violation and G, the
    time line before the first stage, stage counts that agree."""
    from tactile_nlp.estimate import solve_progress

    monkeypatch.setattr(solve_progress, "EVERY_S", 0.0)
    code = main(["solve", str(ROOT / "problems" / "square.yaml"), "--out", str(tmp_path / "o"),
                 *SHORT])
    err = capsys.readouterr().err
    assert code == 0
    lines = err.splitlines()
    first_stage = next(i for i, ln in enumerate(lines) if ln.startswith("stage 1 of"))
    assert any("time line:" in ln for ln in lines[:first_stage])
    its = [ln for ln in lines if re.match(r"\s*stage 1 of \d+ \(main\): IPOPT iteration", ln)]
    assert len(its) >= 3
    assert re.search(r"cost [\d.e+-]+, constraint violation [\d.e+-]+ \(mm, rad\), G so far "
                     r"[\d.e+-]+ mm", its[-1])
    counts = {int(m.group(1)) for m in re.finditer(r"stage \d+ of (\d+)", err)}
    assert len(counts) == 1
    assert "CasADi -" not in err
    from tests.estimate.test_solve_progress import iterations_go_back_only_after_a_new_solve

    assert iterations_go_back_only_after_a_new_solve(err)  # a stage's next solve is said
    r = json.loads((tmp_path / "o" / "result.json").read_text())
    starts = sum(1 for ln in its if "IPOPT iteration 0:" in ln)  # one a solve (a restart too)
    assert starts >= 1 and r["iterations"] >= len(its) - starts


def test_a_staged_solve_counts_its_solves_and_names_the_stage_of_each_line(
        tmp_path, capsys, monkeypatch):
    """Free c after the main solve: every IPOPT line says which stage it belongs to, and
    the solves listed at the end are named (earlier ones, then the result), not numbered
    against a second count beside the stages'; the total says how many it is over."""
    from tactile_nlp.estimate import solve_progress

    monkeypatch.setattr(solve_progress, "EVERY_S", 0.0)
    code = main(["solve", str(ROOT / "problems" / "square.yaml"), "--out", str(tmp_path / "o"),
                 *SHORT, "--set", "estimation.limit_surface=staged"])
    err = capsys.readouterr().err
    assert code == 0
    its = [ln.strip() for ln in err.splitlines() if "IPOPT iteration" in ln]
    line = re.compile(r"stage \d of 3 \((main|free c|spacing check)\): IPOPT iteration")
    assert its and all(line.match(ln) for ln in its)
    assert any(ln.startswith("stage 2 of 3 (free c)") for ln in its)
    from tests.estimate.test_solve_progress import iterations_go_back_only_after_a_new_solve

    assert iterations_go_back_only_after_a_new_solve(err)
    assert not re.search(r"^solve \d+ of \d+", err, flags=re.M)  # one counter: the stages'
    earlier = re.findall(r"^earlier solve \('([^']+)'\)", err, flags=re.M)
    n = len(earlier) + 1
    assert n >= 2 and re.search(r"^the result: ", err, flags=re.M)
    assert f"summed over {n} IPOPT solves: the result and the {n - 1} earlier ones" in err
    r = json.loads((tmp_path / "o" / "result.json").read_text())
    assert [s["stage"] for s in r["stages"]] == earlier


def test_an_outline_of_1024_vertices_is_accepted(tmp_path):
    """An ellipse as a CAD export gives it: 1,024 vertices (the bound was 512)."""
    a = np.linspace(0.0, 2 * np.pi, 1024, endpoint=False)
    poly = np.column_stack([60 * np.cos(a), 40 * np.sin(a)]).round(6).tolist()
    code = main(["simulate", str(ROOT / "problems" / "square.yaml"), "--out",
                 str(tmp_path / "s"), "--set", f"object.polygon={json.dumps(poly)}",
                 "--set", "data.simulate.steps=200"])
    assert code == 0 and (tmp_path / "s" / "contacts.csv").stat().st_size > 1000


def test_a_missing_push_file_is_named_not_the_outline(tmp_path, capsys):
    missing = tmp_path / "motion_surface=abs_shape=hex_a=0_v=100_i=1.000_s=0.600_t=0.000.h5"
    code = main(["import", "mit-push", str(missing), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "no such push file" in err and "outline" not in err


def test_poses_csv_names_knot_sample_and_t(tmp_path):
    assert main(["solve", str(ROOT / "problems" / "square.yaml"), "--out", str(tmp_path / "o"),
                 *SHORT]) == 0
    rows = np.genfromtxt(tmp_path / "o" / "poses.csv", delimiter=",", names=True)
    assert rows.dtype.names == ("knot", "t", "x", "y", "theta", "sample")
    np.testing.assert_array_equal(rows["knot"], np.arange(len(rows)))
    np.testing.assert_array_equal(rows["sample"], 10 * np.arange(len(rows)))  # subsample 10
    np.testing.assert_array_equal(rows["t"], rows["sample"])  # a simulation's t is its step


def test_long_titles_wrap_and_short_ones_stay():
    from tactile_nlp.output.style import wrap_title

    long = "a problem name of many words " * 5
    assert all(len(line) <= 60 for line in wrap_title(long).splitlines())
    assert len(wrap_title(long).splitlines()) > 1
    assert wrap_title("knot 3 of 40 (t = 0.5)") == "knot 3 of 40 (t = 0.5)"


def test_soft_motion_does_not_talk_of_hard_constraints():
    """With soft motion the only equality constraints are the centroid's: the message says
    so."""
    from types import SimpleNamespace

    from tactile_nlp.estimate.plausibility import constraint_words

    soft = SimpleNamespace(structure=SimpleNamespace(motion="soft"))
    hard = SimpleNamespace(structure=SimpleNamespace(motion="hard"))
    assert "hard" not in constraint_words(soft) and "centroid" in constraint_words(soft)
    assert constraint_words(hard) == "hard constraints"


def test_a_long_simulation_reports_its_progress(tmp_path, capsys, monkeypatch):
    from tactile_nlp.data import simulator as exploration

    monkeypatch.setattr(exploration, "PROGRESS_EVERY_S", 0.0)
    assert main(["simulate", str(ROOT / "problems" / "square.yaml"), "--out",
                 str(tmp_path / "s"), "--set", "data.simulate.steps=1200"]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "simulated" in ln and
             " of " in ln]
    assert lines and lines[0].strip().startswith("simulated 1 of 1,200 samples")


def test_a_log_without_truth_gets_figures_that_do_not_pretend_one(tmp_path, monkeypatch):
    """The user's own log (no true_* columns): estimate.png's title has no "G = n/a",
    poses.png's axes show the estimated trajectory, not an error against a truth, and
    the physics freed after the first solve lists each solve once."""
    import matplotlib.figure

    assert main(["simulate", str(ROOT / "problems" / "square.yaml"), "--out",
                 str(tmp_path / "sim"), "--set", "data.simulate.steps=1500",
                 "--set", "data.simulate.step_mm=0.4"]) == 0
    lines = (tmp_path / "sim" / "contacts.csv").read_text().splitlines()
    (tmp_path / "my.csv").write_text(
        "\n".join(",".join(ln.split(",")[:7]) for ln in lines) + "\n")
    (tmp_path / "my.yaml").write_text(
        "name: mine\nprobe: {radius: 5.0}\nfriction: {mu_s: 0.25, mu_c: 0.25}\n"
        "data: {log: my.csv}\nestimation: {subsample: 10}\n")
    texts: dict[str, list[str]] = {}
    real_save = matplotlib.figure.Figure.savefig

    def save(fig, path, *a, **k):  # noqa: ANN001, ANN202
        texts[Path(path).name] = ([fig._suptitle.get_text()] if fig._suptitle else []) + [
            t for ax in fig.axes for t in (ax.get_title(), ax.get_ylabel())]
        return real_save(fig, path, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", save)
    code = main(["solve", str(tmp_path / "my.yaml"), "--out", str(tmp_path / "o")])
    assert code == 0
    est = [t for t in texts["estimate.png"] if t.startswith("Estimate")]
    assert est and "G =" not in est[0] and "n/a" not in est[0]
    assert "estimated x (mm)" in texts["poses.png"]
    assert not any(re.search(r"error \((mm|deg)\)", t) for t in texts["poses.png"])
    assert not any("pose RMSE" in t for t in texts["poses.png"])  # no truth, no figures
    # the physics estimated (a recorded log's default): each IPOPT solve recorded once,
    # so the count the time is summed over is the count of solves run
    stages = json.loads((tmp_path / "o" / "result.json").read_text())["stages"]
    assert len(stages) >= 1
    assert len({(st["iterations"], st["solve_s"]) for st in stages}) == len(stages)


README_MAX_BYTES = 15_500  # "at most about 15 KB": a guide, not a results log

# what the development leaves behind and a user has no use for: issue numbers, branch
# names, commit ids, load averages (the machine's while a number was measured)
DEV_TRACES = {
    "an issue number": r"\bissues? ?#?\d+\b|(?<![\w&])#\d{2,}\b",
    "a commit id": r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b",
    "a branch": r"\bbranch(es)?\b|\bmerged?\b",
    "a load average": r"\bload(?: average)?s? (?:of |about |at )?\d+(?:\.\d+)?(?:[-\u2013]\d)?\b",
}


def user_docs() -> list[Path]:
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def test_the_readme_is_a_guide_of_about_15_kb():
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, f"README.md: {size} bytes (at most {README_MAX_BYTES})"
    text = README.read_text(encoding="utf-8")
    for part in ("Exit codes", "| `t` |", "probe_x", "base:", "cases:", "import tactile_nlp",
                 "LICENSE"):
        assert part in text, part


@pytest.mark.parametrize("doc", user_docs(), ids=lambda p: p.name)
def test_user_docs_hold_no_development_traces(doc):
    text = doc.read_text(encoding="utf-8")
    for what, pattern in DEV_TRACES.items():
        hits = [m.group(0) for m in re.finditer(pattern, text, flags=re.I)]
        assert not hits, f"{doc.name}: {what}: {hits[:5]}"


def test_the_trace_patterns_find_what_they_look_for():
    samples = {"an issue number": "fixed in issue 25", "a commit id": "since 1f8eedd",
               "a branch": "on the branch h24b", "a load average": "at load 4.5"}
    for what, text in samples.items():
        assert re.search(DEV_TRACES[what], text, flags=re.I), what
    clean = "1000000 steps, 4294967295, problems/table1.yaml, 'G' 0.0398 mm, the t column"
    assert not any(re.search(p, clean, flags=re.I) for p in DEV_TRACES.values())


def test_version_and_licence(capsys):
    from tactile_nlp import __version__

    with pytest.raises(SystemExit) as ei:
        main(["--version"])
    assert ei.value.code == 0 and capsys.readouterr().out.strip() == f"tactile-nlp {__version__}"
    meta = (ROOT / "pyproject.toml").read_text()  # (tomllib needs Python 3.11)
    assert f'\nversion = "{__version__}"\n' in meta and '\nlicense = { text = "MIT" }' in meta
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_a_solve_prints_no_library_line_by_default(tmp_path):
    """The command as a user runs it (a subprocess: CasADi and IPOPT write from C too): no
    IPOPT banner, iteration table or EXIT line and no CasADi line on stderr or stdout;
    --verbose is the way to see them."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "tactile_nlp", "solve", str(ROOT / "problems" / "square.yaml"),
         "--out", str(tmp_path / "o"), *SHORT], env=env, capture_output=True, text=True,
        timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    library = re.compile(r"Ipopt|^EXIT:|^iter\s+objective|^CasADi - |^\*{5,}|ipopt_nlp\.cpp",
                         flags=re.M)
    assert not library.search(done.stderr), library.findall(done.stderr)[:3]
    assert not library.search(done.stdout), library.findall(done.stdout)[:3]
    assert "IPOPT iteration" not in done.stdout  # progress goes to stderr, files to stdout


def test_an_editable_install_puts_the_clone_on_the_path():
    """`pip install -e .` with the clone's folder on the path (setuptools does so where
    package-dir is {"": "."}), not a finder that runs after the path: from the folder that
    holds the clone, whose name is the package's, `import tactile_nlp` found the clone's
    folder first and made it a namespace package without the API. The folder on the path
    adds no other importable name: nothing at its top level is a module or a package."""
    meta = (ROOT / "pyproject.toml").read_text()  # (tomllib needs Python 3.11)
    assert re.search(r'^\[tool\.setuptools\]\n(?:#.*\n)*package-dir = \{"" = "\."\}$', meta,
                     re.M)
    top = [p.name for p in ROOT.iterdir() if not p.name.startswith(".") and (
        p.suffix == ".py" or (p / "__init__.py").exists())]
    assert top == ["tactile_nlp"]
