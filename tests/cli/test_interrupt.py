"""Ctrl-C, as a terminal sends it (SIGINT to the whole process group, the local cluster's workers
included), during the long runs: one line naming what was done, the workers stopped, exit 130,
and for simulate and compare the summary of what finished, marked as interrupted. Each run is
stopped as soon as its progress bar (standard error on a terminal) shows a finished task, so the
tests wait on the run's own progress, not on a clock.

Bugs caught: an 11-frame KeyboardInterrupt traceback (one worker) or a traceback per worker
process and Dask comm (two workers); the throws done thrown away; worker processes left running
after the command exits; a summary that does not say it is partial."""

import json
import os
import re
import signal

from conftest import run_on_terminal

BAR = re.compile(r"(\d+)/(\d+) \[")


def _interrupt_after_first_task(argv, tmp_path):
    """Run ``bat-opt ARGV`` with standard error on a terminal (where the progress bar is drawn)
    and standard output in a file, in a process group of its own; send SIGINT to the group once
    the bar shows a task done. Returns (exit code, stdout, stderr as the terminal shows it,
    the tasks done when Ctrl-C was sent, the process group)."""
    state = {}

    def on_output(seen, p):
        if "done" not in state:
            counts = [int(k) for k, _ in BAR.findall(seen.decode(errors="replace"))]
            if counts and max(counts) >= 1:
                state["done"] = max(counts)
                os.killpg(p.pid, signal.SIGINT)

    out_path = tmp_path / "stdout"
    with open(out_path, "wb") as out:
        p, seen = run_on_terminal(argv, stdout=out, on_output=on_output, start_new_session=True,
                                  # a shell that runs the tests in the background ignores SIGINT; a terminal does not
                                  preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    sent, done = "done" in state, state.get("done")
    assert sent, "the run ended before its progress bar showed a task done"
    return p.returncode, out_path.read_text(), seen.decode(errors="replace"), done, p.pid


def _text_lines(terminal: str):
    """What the terminal shows once the (cleared) progress bar is gone: the lines of text."""
    lines = []
    for raw in terminal.replace("\r\n", "\n").split("\n"):
        last = raw.split("\r")[-1].replace("\x1b[A", "").strip()
        if last and not BAR.search(last):
            lines.append(last)
    return lines


def _alive_in_group(pgid):
    """The processes of group ``pgid`` that are alive (not zombies: a zombie has ended, and waits
    for init to reap it once its parent has exited), from /proc: [(pid, command)]."""
    alive = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:   # ended meanwhile
            continue
        # pid (comm) state ppid pgrp ...: comm may hold spaces and parentheses, the rest follows its last ")"
        comm, rest = stat[stat.index("(") + 1:stat.rindex(")")], stat[stat.rindex(")") + 2:].split()
        if int(rest[2]) == pgid and rest[0] not in "ZX":
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if cmd:   # an empty command line: the process is exiting (its memory released already)
                alive.append((int(entry), cmd))
    return alive


def _assert_group_gone(pgid):
    """No process of the command's group (its cluster's workers) outlives it: multiprocessing's
    resource tracker aside, which ends by itself once it reads the end of its pipe from the
    ended command."""
    assert [(pid, cmd) for pid, cmd in _alive_in_group(pgid) if "multiprocessing.resource_tracker" not in cmd] == []


def _interrupted_line(terminal, what):
    lines = _text_lines(terminal)
    assert "Traceback" not in terminal and "Error" not in terminal, terminal
    assert len(lines) == 1, lines
    m = re.fullmatch(rf"bat-opt: interrupted \(Ctrl-C\): (\d+) of (\d+) {what} done(; not written: .*)?", lines[0])
    assert m, lines
    return int(m.group(1)), int(m.group(2)), m.group(3)


def test_ctrl_c_in_simulate_reports_the_throws_done(tmp_path):
    """One process: the throws done before Ctrl-C are summarised, the header says the run was
    interrupted and how far it got, and the plot is said not to be written (and is not)."""
    code, out, err, seen, pgid = _interrupt_after_first_task(
        ["simulate", "--throws", "40", "--seed", "2", "--plot", tmp_path / "sim.png"], tmp_path)
    assert code == 130   # 128 + SIGINT, as a shell reports it
    done, total, unwritten = _interrupted_line(err, "throws")
    assert total == 80 and seen <= done < total and str(tmp_path / "sim.png") in unwritten
    assert not (tmp_path / "sim.png").exists()
    head = re.search(r"INTERRUPTED \(Ctrl-C\) after (\d+) of 80 throws \(plan-once (\d+), replan (\d+) of 40\)", out)
    assert head and int(head.group(1)) == done == int(head.group(2)) + int(head.group(3)), out
    # each mode's summary counts its throws done, not the 40 asked for
    for mode, k in (("plan-once", head.group(2)), ("replan", head.group(3))):
        assert re.search(rf"discretised, {mode}: \d+ of {k} throws planned", out), out
    _assert_group_gone(pgid)


def test_ctrl_c_in_simulate_on_two_workers_stops_them_and_reports_in_json(tmp_path):
    code, out, err, seen, pgid = _interrupt_after_first_task(
        ["simulate", "--throws", "40", "--mode", "plan-once", "--workers", "2", "--json"], tmp_path)
    assert code == 130
    done, total, _ = _interrupted_line(err, "throws")
    doc = json.loads(out)
    assert doc["interrupted"] is True and doc["throws_done"] == {"plan-once": done}
    assert doc["summaries"][0]["throws"] == done and seen <= done < total == 40
    _assert_group_gone(pgid)


def test_ctrl_c_in_compare_reports_the_problems_done(tmp_path):
    code, out, err, seen, pgid = _interrupt_after_first_task(
        ["compare", "--random", "3000", "--planners", "discretised", "--csv", tmp_path / "rows.csv"], tmp_path)
    assert code == 130
    done, total, unwritten = _interrupted_line(err, "problems")
    assert total == 3000 and seen <= done < total and "rows.csv" in unwritten
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stdout"]   # no CSV, no temporary file
    assert f"INTERRUPTED (Ctrl-C) after {done} of 3000 problems" in out and f"{done} problem(s)" in out
    assert re.search(rf"discretised +found +\d+/{done} ", out), out
    _assert_group_gone(pgid)


def test_ctrl_c_in_sweep_says_how_many_throws_were_done(tmp_path):
    code, out, err, seen, pgid = _interrupt_after_first_task(
        ["sweep", "--param", "task.restitution=0.5,0.9", "--throws", "40", "--mode", "plan-once", "--workers", "2"],
        tmp_path)
    assert code == 130 and out == ""
    done, total, _ = _interrupted_line(err, "throws")
    assert total == 80 and seen <= done < total
    _assert_group_gone(pgid)


def test_ctrl_c_outside_a_run_of_tasks_is_one_line_and_130(monkeypatch, capsys):
    """Ctrl-C in a solve (the scan, a plot being drawn): no run of tasks to report on, one line
    and 130 all the same (bug caught: the KeyboardInterrupt's traceback from the scan's depths)."""
    from bat_opt.cli import main, solve

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(solve, "run", interrupted)
    assert main(["solve"]) == 130
    out, err = capsys.readouterr()
    assert out == "" and err == "bat-opt: interrupted (Ctrl-C)\n"
