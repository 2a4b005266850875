"""Parameter sweeps: the grid, the Wilson interval against an independent computation, and the
CLI's table, CSV and plot. Catches: a grid that drops the last value, a sweep that does not set
the key it names (every row identical), an interval that is the naive normal one."""

import json
import math
import re

import pytest

from bat_opt.analysis.sweep import SweepError, combinations, parse_param, problem_for, wilson
from bat_opt.problem import problem_data

from conftest import EXAMPLES, run_cli


def test_ranges_and_lists_parse_to_their_values():
    assert parse_param("task.restitution=0.4:1.0:7").values == pytest.approx((0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0))
    assert parse_param("task.planning_latency=0.002,0.005,0.01").values == (0.002, 0.005, 0.01)
    assert parse_param("model.impact=rigid,paper").values == ("rigid", "paper")
    assert parse_param("task.target=[1.5,0.1];[2.0,0.5]").values == ([1.5, 0.1], [2.0, 0.5])
    combos = combinations([parse_param("a.x=1,2"), parse_param("b.y=3,4,5")])
    assert combos == [{"a.x": 1, "b.y": 3}, {"a.x": 1, "b.y": 4}, {"a.x": 1, "b.y": 5},
                      {"a.x": 2, "b.y": 3}, {"a.x": 2, "b.y": 4}, {"a.x": 2, "b.y": 5}]


@pytest.mark.parametrize("spec, words", [("restitution=0.5", "expected TABLE.KEY=VALUES"),
                                         ("task.restitution=0:1:0", "COUNT in [1, 100]"),
                                         ("task.restitution=a b", "is not a value")])
def test_bad_specifications_say_what_is_expected(spec, words):
    with pytest.raises(SweepError, match=re.escape(words)):
        parse_param(spec)


def test_every_value_goes_through_the_schema():
    data = problem_data(EXAMPLES / "fig8a_pingpong.toml")
    assert problem_for(data, {"task.restitution": 0.5}).task.restitution == 0.5
    with pytest.raises(SweepError, match=r"task.restitution=1.5: task.restitution = 1.5: must be in \[0, 1\]"):
        problem_for(data, {"task.restitution": 1.5})
    with pytest.raises(SweepError, match="unknown key"):
        problem_for(data, {"task.restitutoin": 0.5})


def test_wilson_interval_against_its_closed_form_by_another_route():
    """The Wilson interval's ends are the roots in p of (k/n - p)^2 = z^2 p (1 - p) / n."""
    z = 1.959963984540054
    for k, n in ((0, 10), (3, 10), (10, 10), (57, 200)):
        lo, hi = wilson(k, n)
        a, b, c = 1 + z * z / n, -(2 * k / n + z * z / n), (k / n) ** 2
        disc = math.sqrt(b * b - 4 * a * c)
        assert (lo, hi) == pytest.approx(((-b - disc) / (2 * a), (-b + disc) / (2 * a)), abs=1e-12)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_the_sweep_command_prints_writes_and_plots(capsys, tmp_path):
    """A crawling arm (Omega 0.01 rad/s) plans nothing, the Table I arm plans most throws: the two
    rows must differ, so a sweep that does not set the key it names is caught."""
    argv = ["sweep", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--param",
            "arm.omega=[0.01,0.01];[0.85,5.0]", "--throws", "3", "--seed", "1", "--mode", "plan-once",
            "--csv", tmp_path / "s.csv", "--plot", tmp_path / "s.png"]
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    lines = (tmp_path / "s.csv").read_text().splitlines()
    assert lines[0] == "arm.omega,throws,planned,success,success_rate,ci95_low,ci95_high"
    planned = [int(line.split(",")[-5]) for line in lines[1:]]
    assert len(planned) == 2 and planned[0] == 0 and planned[1] >= 2
    assert "arm.omega=[0.01, 0.01]" in out and "none planned" in out
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_integer_ranges_and_the_hit_time_key():
    assert parse_param("planner.samples=100:400:4").values == (100, 200, 300, 400)
    assert parse_param("task.restitution=0:1:3").values == (0, 0.5, 1.0)
    with pytest.raises(SweepError, match="the closed loop chooses the hit time itself"):
        combinations([parse_param("task.hit_time=0.3,0.5")])


def test_a_sweep_under_both_modes_is_the_two_single_mode_sweeps(capsys, tmp_path):
    """--mode both (the default, as simulate's) runs every combination under plan-once and replan
    on the same throws: its rows (here its CSV, which also holds the mode column) are exactly those
    of the two single-mode sweeps, each tagged with its mode (bugs caught: the outcomes of one mode
    sliced into the other's rows, other throws per mode, a mode column missing from the CSV)."""
    base = ["sweep", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--param", "task.restitution=0.5,0.9",
            "--throws", "2", "--seed", "4"]
    single = {}
    for mode in ("plan-once", "replan"):
        code, out, err = run_cli(capsys, *base, "--mode", mode, "--json")
        assert code == 0, err
        single[mode] = {r["params"]["task.restitution"]: r for r in json.loads(out)["rows"]}
        assert all("mode" not in r["params"] for r in single[mode].values())
    code, _, err = run_cli(capsys, *base, "--csv", tmp_path / "b.csv")
    assert code == 0, err
    lines = (tmp_path / "b.csv").read_text().splitlines()
    assert lines[0] == "task.restitution,mode,throws,planned,success,success_rate,ci95_low,ci95_high"
    rows = [dict(zip(lines[0].split(","), line.split(","))) for line in lines[1:]]
    assert [r["mode"] for r in rows] == ["plan-once", "plan-once", "replan", "replan"]
    for r in rows:
        one = single[r["mode"]][float(r["task.restitution"])]
        assert (int(r["throws"]), int(r["planned"]), int(r["success"])) == (one["throws"], one["planned"], one["success"])
    assert all(int(r["planned"]) > 0 for r in rows)   # the rows compared hold plans, not only zeros
