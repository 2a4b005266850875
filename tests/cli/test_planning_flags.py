"""One set of planning flags: every subcommand that plans (solve, export, compare, simulate,
sweep) accepts the same flags with the same defaults, each maps to one problem key or planner
option, and a flag given on the command line reaches the plan (it is not silently dropped)."""

import json

import pytest

from bat_opt.cli import build_parser
from bat_opt.cli.common import PROBLEM_FLAGS
from bat_opt.planners.base import cli_options

from conftest import EXAMPLES, run_cli

PLANNING = ("solve", "export", "compare", "simulate", "sweep")


def _actions(command):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {opt: a for a in sub.choices[command]._actions for opt in a.option_strings}


def _planning(command):
    acts = _actions(command)
    names = [flag for flag, *_ in PROBLEM_FLAGS] + [f"--{o.name.replace('_', '-')}" for o in cli_options()] \
        + ["--hit-time", "--ignore-hit-time"]
    missing = [n for n in names if n not in acts]
    return missing, {n: (acts[n].default, tuple(acts[n].choices or ()), acts[n].type) for n in names if n in acts}


def test_every_planning_subcommand_takes_the_same_planning_flags_with_the_same_defaults():
    """Bugs caught: simulate without --friction or --selection, export without --policy or
    --solver, compare without --samples, --impact or --hit-time, sweep without them all (as they
    were), or one subcommand defaulting a flag differently."""
    reference = None
    for command in PLANNING:
        missing, flags = _planning(command)
        assert missing == [], (command, missing)
        reference = reference or flags
        assert flags == reference, command
    # the defaults are None (the problem file's value) except the switch
    assert all(default in (None, False) for default, _, _ in reference.values())


def test_the_closed_loop_commands_share_their_loop_flags():
    """simulate and sweep take the same --mode (both by default), --truth, --noiseless and --drop
    (bug caught: sweep refusing --mode both and lacking --noiseless and --drop, as it did)."""
    sim, swp = _actions("simulate"), _actions("sweep")
    for flag in ("--mode", "--truth", "--noiseless", "--drop", "--planner", "--seed", "--throws"):
        a, b = sim[flag], swp[flag]
        assert (a.default, tuple(a.choices or ())) == (b.default, tuple(b.choices or ())), flag
    assert sim["--mode"].default == "both"


def _solve(capsys, *argv):
    code, out, err = run_cli(capsys, "solve", *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_a_planning_flag_reaches_the_plan_in_every_subcommand(capsys, tmp_path):
    """--friction 0.3 plans the frictional impact in solve (the plan says mu = 0.3, at another
    energy than without), export and compare (their plans have solve's frictional energy, not the
    frictionless one). Bug caught: a flag parsed and dropped."""
    plain, rough = _solve(capsys), _solve(capsys, "--friction", "0.3")
    assert plain["model"]["friction"] == 0 and rough["model"]["friction"] == 0.3
    assert rough["energy"] != plain["energy"]
    code, _, err = run_cli(capsys, "export", "--friction", "0.3", "--format", "json", "--out", tmp_path / "c.json")
    assert code == 0, err
    exported = json.loads((tmp_path / "c.json").read_text())["meta"]["plan"]
    assert exported["energy"] == pytest.approx(rough["energy"], rel=1e-12)
    # the file says what the plan assumed, so that the arm's run can be traced to it
    assert exported["model"] == {"impact": "rigid", "energy": "rigid", "friction": 0.3}
    assert exported["selection"] == "min-energy"
    code, out, err = run_cli(capsys, "compare", EXAMPLES / "fig5_6_ellipse.toml", "--planners", "discretised",
                             "--friction", "0.3", "--json")
    assert code == 0, err
    row = json.loads(out)["rows"][0]
    assert row["energy"] == pytest.approx(rough["energy"], rel=1e-12)


def test_hit_time_scan_unsets_the_files_hit_time(capsys):
    """--hit-time scan is --ignore-hit-time: the ping-pong file's 0.45 s gives way to the scan's
    earliest hit time (bug caught: 'scan' parsed as a number, or accepted and the file's time kept)."""
    pingpong = EXAMPLES / "fig8a_pingpong.toml"
    fixed, scan, ignore = (_solve(capsys, pingpong, *extra) for extra in
                           ([], ["--hit-time", "scan"], ["--ignore-hit-time"]))
    assert fixed["t_hit"] == pytest.approx(0.45, abs=1e-12)
    assert scan["t_hit"] != fixed["t_hit"] and scan == {**ignore, "solve_time_s": scan["solve_time_s"]}


def test_a_planning_flag_in_a_sweep_is_the_same_as_writing_its_key_in_the_file(capsys, tmp_path):
    """sweep --selection robust --friction 0.2 gives the rows of a file that sets
    planner.selection = "robust" and task.friction = 0.2 (bug caught: the sweep's problems built
    from the file's tables without the command line's keys)."""
    text = (EXAMPLES / "fig5_6_ellipse.toml").read_text()
    assert "[planner]" not in text and "friction" not in text
    edited = tmp_path / "rough.toml"
    edited.write_text(text.replace("[task]\n", "[task]\nfriction = 0.2\n", 1) + '\n[planner]\nselection = "robust"\n')
    common = ["--param", "task.restitution=0.8", "--throws", "3", "--seed", "3", "--mode", "plan-once", "--json"]
    runs = []
    for argv in ([EXAMPLES / "fig5_6_ellipse.toml", "--selection", "robust", "--friction", "0.2"], [edited],
                 [EXAMPLES / "fig5_6_ellipse.toml"]):
        code, out, err = run_cli(capsys, "sweep", *argv, *common)
        assert code == 0, err
        runs.append([(r["planned"], r["success"], r["summary"]["table_ii"]) for r in json.loads(out)["rows"]])
    flags, file, plain = runs
    assert flags == file
    assert flags != plain   # the keys change the loop's plans, so the equality above is not vacuous


def test_a_runs_output_says_which_problem_keys_the_command_line_set(capsys):
    """simulate, compare and sweep put the planning flags they were given on record, in their JSON
    ("overrides") and as a line of their text header; without flags there is no such key (bug
    caught: a run whose output cannot tell that it was planned with friction)."""
    runs = {
        "simulate": ["simulate", "--throws", "1", "--mode", "plan-once", "--noiseless"],
        "compare": ["compare", "--random", "1", "--planners", "discretised"],
        "sweep": ["sweep", "--param", "task.restitution=0.8", "--throws", "1", "--mode", "plan-once", "--noiseless"],
    }
    for name, argv in runs.items():
        code, out, err = run_cli(capsys, *argv, "--friction", "0.2", "--selection", "robust", "--json")
        assert code in (0, 1), err
        assert json.loads(out)["overrides"] == {"task.friction": 0.2, "planner.selection": "robust"}, name
        code, out, err = run_cli(capsys, *argv, "--json")
        assert "overrides" not in json.loads(out), name
    code, out, err = run_cli(capsys, *runs["simulate"], "--friction", "0.2")
    assert 'overrides planner.selection = "robust"' not in out and "overrides task.friction = 0.2" in out
