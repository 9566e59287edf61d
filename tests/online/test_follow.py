"""``track PROBLEM --follow``: a writer process appends the log at 250 Hz (stamps = its wall
clock, seconds) with faults in it (a repeated row, a NaN row, a line of garbage, a pause, a
truncated last line); the follower takes it as it grows, ends after --idle-s, writes its
results with every fault counted, and keeps up with the writer; stdin as a source, and
SIGTERM ends a run with the results written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.estimate.pipeline import load_data

ROOT = Path(__file__).resolve().parents[2]

WRITER = textwrap.dedent("""
    import sys, time
    src, dst, pause_at = sys.argv[1], sys.argv[2], int(sys.argv[3])
    lines = open(src).read().splitlines()
    out = open(dst, "w")
    out.write(lines[0] + "\\n"); out.flush()
    start = time.time()
    for i, line in enumerate(lines[1:]):
        if i == pause_at:
            time.sleep(1.2)  # a stalled writer, longer than a solve under load
            start += 1.2
        while time.time() < start + i / 250.0:
            time.sleep(0.0002)
        cells = line.split(",")
        cells[0] = repr(time.time())
        row = ",".join(cells)
        out.write(row + "\\n")
        if i == 20:
            out.write(row + "\\n")  # the same row again: a duplicate stamp
        if i == 40:
            out.write(repr(time.time() + 1e-5) + ",nan,nan" + "," * (len(cells) - 3) + "\\n")
        if i == 60:
            out.write("garbage\\n")
        out.flush()
    out.write(row[: len(row) // 2])  # a truncated last line
    out.flush()
""")


@pytest.fixture(scope="module")
def written(tmp_path_factory, square_yaml, tiny_overrides):
    """The tiny square log as CSV and a problem following it (t in seconds)."""
    d = tmp_path_factory.mktemp("follow")
    problem = load_problem(square_yaml, tiny_overrides)
    log, _, _ = load_data(problem)
    save_csv(log, d / "source.csv")
    (d / "writer.py").write_text(WRITER)
    (d / "p.yaml").write_text(
        "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
        "probe: {radius: 5.0}\ndata: {log: live.csv}\n"
        "estimation: {subsample: 10, control_points: 6, physics: {c: known, mu_c: known}}\n"
        "online: {time_unit_s: 1.0}\n")
    return d, len(log)


def run_track(d: Path, out: str, *extra: str, stdin=None, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "tactile_nlp.cli", "track", str(d / "p.yaml"),
                             "--out", str(d / out), "--no-plots", "--follow", *extra],
                            stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, **kw)


@pytest.mark.slow  # 7-13 s: the default suite keeps the cheaper tests of this path
def test_follow_a_file_as_it_is_written(written):
    d, n_rows = written
    (d / "live.csv").write_text("")
    track = run_track(d, "out", "--idle-s", "2.5", "--stall-s", "0.2")
    while "following" not in track.stderr.readline():  # up (window built): start writing
        pass
    writer = subprocess.run([sys.executable, str(d / "writer.py"), str(d / "source.csv"),
                             str(d / "live.csv"), "300"], timeout=60)
    assert writer.returncode == 0
    out, err = track.communicate(timeout=120)
    assert track.returncode in (0, 3), err  # 3: the tiny log ends inside the start-up
    result = json.loads((d / "out" / "result.json").read_text())
    o = result["online"]
    f = o["faults"]
    assert o["source"].startswith("follow ")
    assert (f["duplicates"], f["nan_rows"], f["bad_lines"], f["truncated_lines"]) == (1, 1, 1, 1)
    assert f["stalls"] >= 1 and f["longest_stall_s"] >= 0.3
    assert result["n_timesteps"] == len(range(0, n_rows, 10))  # every knot of the log
    # one row an update, each knot solved once (a follower behind takes several together)
    table = (d / "out" / "track.csv").read_text().splitlines()
    col = table[0].split(",")
    ks, kn = col.index("knots_solved"), col.index("knot")
    cells = [r.split(",") for r in table[1:]]
    assert o["updates"] == len(cells)
    assert sum(int(c[ks]) for c in cells) == result["n_timesteps"] - 1
    assert all(int(a[kn]) < int(b[kn]) for a, b in zip(cells, cells[1:]))
    assert len(out.splitlines()) >= 3  # an estimate line an update (then the file names)
    # behind the writer: publication (wall) minus the stamp of the knot's last row
    rows = (d / "out" / "track.csv").read_text().splitlines()
    head = rows[0].split(",")
    it, iw, il = head.index("t"), head.index("wall_s"), head.index("latency_ms")
    cells = [r.split(",") for r in rows[1:]]
    behind = np.array([float(c[iw]) - float(c[it]) for c in cells])
    busy = sum(float(c[il]) for c in cells) / 1e3
    # published after the row was written, and never further behind than the tracker's own
    # compute time (the follower does not wait while rows are there; the time it takes
    # depends on the machine: results/online.md measures it)
    assert np.all(behind > 0) and behind[-1] < busy + 0.5


def test_follow_stdin_and_sigterm_end_with_results(written):
    d, _ = written
    track = run_track(d, "stdin", "--source", "-", "--idle-s", "60", stdin=subprocess.PIPE)
    lines = (d / "source.csv").read_text().splitlines()
    track.stdin.write("\n".join(lines[:400]) + "\n")
    track.stdin.flush()
    line = "-"
    while line and not line.startswith("39,"):  # the estimate with the 40th knot is out
        line = track.stdout.readline()
    assert line, "the follower ended before the 40th knot"
    track.send_signal(signal.SIGTERM)
    out, err = track.communicate(timeout=60)
    assert track.returncode in (0, 3), err
    result = json.loads((d / "stdin" / "result.json").read_text())
    assert result["online"]["source"] == "follow stdin"
    assert result["n_timesteps"] == len(range(0, 399, 10))


def test_the_trackers_own_busy_time_is_no_stall():
    """A steady writer and a tracker that takes 0.3 s a solve (stall time 0.1 s): the rows
    written meanwhile are read as soon as it is free, so no stall is counted; one update
    per solve, however many knots it took together. A writer's own pause of 0.3 s is one."""
    import time
    from types import SimpleNamespace

    from tactile_nlp.online.follow import Stop, _loop
    from tactile_nlp.online.stream import StreamFaults

    class Source:  # lines written at 1 kHz from the start, nothing from ``pause`` to +``hold``
        def __init__(self, pause=None, hold=0.3):
            self.start, self.given, self.closed, self.pause = time.perf_counter(), 0, False, pause
            self.header, self.hold = True, hold

        def lines(self):
            now = time.perf_counter() - self.start
            if self.pause is not None and self.pause <= now < self.pause + self.hold:
                now = self.pause
            n = min(int(1000 * now), 900)
            out = [f"{k},0,0,0,0,0,1,1" for k in range(self.given, n)]
            if self.header:
                out.insert(0, "t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y,in_contact")
                self.header = False
            self.given = n
            self.closed = n >= 900
            return out

        def leftover(self):
            return False

        def close(self):
            pass

    class Busy:  # a knot every 100 rows, 0.3 s a solve
        def __init__(self, solve_s):
            self.faults, self.knots, self.subsample = StreamFaults(), [0], 100
            self.problem = SimpleNamespace(online=SimpleNamespace(time_unit_s=0.001))
            self.rows, self.solve_s = 0, solve_s

        def add(self, s):
            self.rows += 1
            if self.rows % 100:
                return 0
            self.knots.append(self.rows)
            return 1

        def solve(self, now, t):
            time.sleep(self.solve_s)
            return SimpleNamespace(solved=True, t=t, knot=len(self.knots) - 1, latency_ms=1.0)

        def refresh_band(self):
            pass

    busy = Busy(0.3)
    rep, _, err = _loop(busy, Source(), 2.0, 0.1, None, None, 0.001, Stop())
    assert err is None and busy.faults.stalls == 0 and busy.faults.bad_lines == 0
    assert len(rep.updates) < len(busy.knots) - 1 == 9  # behind: knots taken together
    assert sum(u.knots_solved for u in rep.updates) == 9
    assert all(a.knot < b.knot for a, b in zip(rep.updates, rep.updates[1:]))
    steady = Busy(0.0)
    _loop(steady, Source(pause=0.4), 2.0, 0.1, None, None, 0.001, Stop())
    assert steady.faults.stalls == 1 and steady.faults.longest_stall_s >= 0.25
    # a pause that outlasts a solve: the stall is the wait after the solve, not the solve
    # (a knot's rows to 0.1 s, a 0.5 s solve, the next rows at 0.9 s: about 0.3 s waited)
    slow = Busy(0.5)
    _loop(slow, Source(pause=0.1, hold=0.8), 2.0, 0.1, None, None, 0.001, Stop())
    assert slow.faults.stalls == 1 and 0.15 < slow.faults.longest_stall_s < 0.6
