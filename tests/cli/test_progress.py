"""Progress on a terminal, none elsewhere: a scan that runs longer than about two seconds shows a
progress bar when standard error is a terminal, and a run whose standard error is not a terminal
shows none, unless --progress asks for it: then plain lines every few seconds, not a bar. Catches:
a bar forced on pipes and logs, or long runs that show nothing."""

import io
import os
import re
import subprocess
import sys

import pytest

from conftest import EXAMPLES, run_on_terminal

SLOW = (EXAMPLES / "fig5_6_ellipse.toml").read_text() + """
[planner]
samples = 12000
time_step = 0.001
policy = "min-energy"
"""


def _run_with_terminal_stderr(argv, **env):
    p, out = run_on_terminal(argv, env={**os.environ, **env})
    return p.returncode, out.decode(errors="replace")


def test_a_long_scan_shows_progress_on_a_terminal_and_none_on_a_pipe(tmp_path):
    """The bar's delay is set to 0 (BAT_OPT_PROGRESS_DELAY) so that what is tested does not depend
    on how fast this machine scans (bug caught: on a fast machine the scan ended inside the default
    2 s delay and the test saw no bar); the pipe gets none even so."""
    problem = tmp_path / "slow.toml"
    problem.write_text(SLOW)
    code, err = _run_with_terminal_stderr(["solve", str(problem)], BAT_OPT_PROGRESS_DELAY="0")
    assert code == 0 and "hit times" in err and "chunk" in err
    r = subprocess.run([sys.executable, "-m", "bat_opt", "solve", str(problem)], capture_output=True, text=True,
                       env={**os.environ, "BAT_OPT_PROGRESS_DELAY": "0"})
    assert r.returncode == 0 and r.stderr == ""


def test_the_progress_delay_is_the_default_unless_the_environment_sets_it(monkeypatch):
    """The bar waits PROGRESS_DELAY (2 s) unless BAT_OPT_PROGRESS_DELAY says otherwise (bugs
    caught: the override ignored, so the terminal test above depends on the machine's speed again;
    a default of 0 that flashes a bar on every quick solve)."""
    from bat_opt.planners.base import PROGRESS_DELAY, progress_delay
    monkeypatch.delenv("BAT_OPT_PROGRESS_DELAY", raising=False)
    assert PROGRESS_DELAY == 2.0 and progress_delay() == PROGRESS_DELAY
    for raw, value in (("0", 0.0), ("1.5", 1.5), ("30", 30.0)):
        monkeypatch.setenv("BAT_OPT_PROGRESS_DELAY", raw)
        assert progress_delay() == value


@pytest.mark.parametrize("raw", ["-1", "soon", "nan"])
def test_a_bad_progress_delay_is_one_line_naming_it(raw, tmp_path):
    """A bad BAT_OPT_PROGRESS_DELAY is refused with one line naming it, exit 2, no traceback
    (bug caught: a float() ValueError traceback from inside the scan). The problem scans several
    chunks, so the bar, and with it the delay, is asked for."""
    problem = tmp_path / "slow.toml"
    problem.write_text(SLOW)
    r = subprocess.run([sys.executable, "-m", "bat_opt", "solve", str(problem)], capture_output=True, text=True,
                       env={**os.environ, "BAT_OPT_PROGRESS_DELAY": raw})
    assert r.returncode == 2, r.stderr
    assert "BAT_OPT_PROGRESS_DELAY" in r.stderr and repr(raw) in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


# --- --progress: progress in a log too --------------------------------------------------------

PLAIN = re.compile(r"progress  (.+): (\d+)/(\d+) done after \d+ s(, about \d+ s left)?")


@pytest.mark.parametrize("argv, desc, total", [
    (["simulate", "--throws", "2", "--mode", "plan-once"], "plan-once", 2),
    (["compare", "--random", "3", "--planners", "discretised"], "compare", 3),
    (["sweep", "--param", "task.restitution=0.5,0.9", "--throws", "1", "--mode", "plan-once"], "sweep", 2),
    (["sweep", "--param", "task.restitution=0.5,0.9", "--throws", "1"], "sweep", 4),   # both modes: 2 x 2
])
def test_progress_forces_plain_lines_where_standard_error_is_a_log(argv, desc, total):
    """With --progress and standard error redirected: plain lines, no carriage-return bar, the
    last one saying every task is done; without it nothing (bug caught: a 63 s simulate with
    stderr in a log printing nothing, and no way to ask)."""
    r = subprocess.run([sys.executable, "-m", "bat_opt", *argv, "--progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "\x1b" not in r.stderr
    lines = r.stderr.splitlines()
    assert lines and all(PLAIN.fullmatch(line) for line in lines), r.stderr
    last = PLAIN.fullmatch(lines[-1])
    assert (last.group(1), int(last.group(2)), int(last.group(3)), last.group(4)) == (desc, total, total, None)
    quiet = subprocess.run([sys.executable, "-m", "bat_opt", *argv], capture_output=True, text=True)
    assert quiet.returncode == 0 and quiet.stderr == ""
    if argv[0] == "sweep":   # --progress changes no result (simulate's and compare's reports hold timings)
        assert quiet.stdout == r.stdout


def test_plain_progress_lines_come_every_interval_and_at_the_end(monkeypatch, capsys):
    """The line-writer on a clock of our own (no waiting): a line once PROGRESS_INTERVAL has
    passed since the last, none in between, the last at the end, with the rate's estimate of
    what is left. Bug caught: a line per task (a log flooded) or none until the end."""
    from bat_opt import parallel

    now = [100.0]
    monkeypatch.setattr(parallel.time, "monotonic", lambda: now[0])
    monkeypatch.setattr(sys, "stderr", io.StringIO())   # not a terminal
    bar = parallel.Progress(10, "throws", parallel.PROGRESS_ALWAYS)
    for step in (1.0, 1.0, 3.0, 1.0, 4.0, 1.0, 1.0, 1.0, 1.0, 1.0):   # the seconds each task takes
        now[0] += step
        bar.update()
    bar.close()
    lines = sys.stderr.getvalue().splitlines()
    # 5 s after the start the 3rd task ends (t = 5): a line; 5 s after that the 5th (t = 10)
    assert lines == ["progress  throws: 3/10 done after 5 s, about 12 s left",
                     "progress  throws: 5/10 done after 10 s, about 10 s left",
                     "progress  throws: 10/10 done after 15 s"]
    stderr = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stderr)
    quiet = parallel.Progress(3, "throws", True)   # the default: a bar on a terminal, nothing in a log
    quiet.update()
    quiet.close()
    assert stderr.getvalue() == ""
