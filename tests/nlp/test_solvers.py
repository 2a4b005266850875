"""The NLP solver choice: CasADi ``sqpmethod`` (qpOASES) with Ipopt as its fall-back, against
Ipopt alone (``solver="ipopt"``), the reference of the speed issue; the fall-back path forced;
solver failures as statuses."""

import math
from dataclasses import replace

import pytest

from bat_opt import Status, default_problem, load_problem, solve
from bat_opt.analysis.random_problems import random_problems
from bat_opt.candidates import evaluate
from bat_opt.planners import PlannerError
from formulations import _nlp, _solve

from conftest import EXAMPLES

ENERGY_TIE = 1e-6   # J: the acceptance bound between a solver and the Ipopt reference

#: (problem, hit time): the paper's examples at hit times they plan at, and random problems of
#: the compare run at their discretised hit times (found below)
EXAMPLE_CASES = [
    ("default", lambda: default_problem(), 0.38),
    ("default, paper models", lambda: replace(default_problem(), model=replace(
        default_problem().model, impact="paper", energy="paper")), 0.39),
    ("fig8a_pingpong", lambda: load_problem(EXAMPLES / "fig8a_pingpong.toml"), 0.45),
    ("fig8b_hexagon", lambda: load_problem(EXAMPLES / "fig8b_hexagon.toml"), 0.30),
    ("fig7_polygon", lambda: load_problem(EXAMPLES / "fig7_polygon.toml"), 0.415),
    ("capsule", lambda: load_problem(EXAMPLES / "capsule.toml"), None),
]


def _agree(P, **opts):
    """Both solvers on P: their plans, each verified (ok) or both failed alike."""
    ip = solve(P, "nlp", solver="ipopt", **opts)
    sq = solve(P, "nlp", solver="sqp", **opts)
    assert ip.status is sq.status, (ip.reason, sq.reason)
    if ip.ok:
        assert abs(sq.energy - ip.energy) <= ENERGY_TIE, (sq.energy, ip.energy)
        assert sq.target_error <= 1e-6 and ip.target_error <= 1e-6   # both re-simulated
    return ip, sq


@pytest.mark.parametrize("name, make, t", EXAMPLE_CASES, ids=[c[0] for c in EXAMPLE_CASES])
def test_sqp_reaches_the_ipopt_optimum_on_the_examples(name, make, t):
    """Bug caught: an SQP configuration (tolerances, QP solver, fall-back rule) that stops at a
    different point than Ipopt, or at a point the re-simulation rejects."""
    P = make()
    if t is None:
        t = solve(P, "discretised").t_hit
    ip, sq = _agree(P, hit_time=t)
    assert ip.ok and sq.ok
    assert ip.solver == "Ipopt" and sq.solver in ("sqpmethod", "Ipopt")


def test_sqp_reaches_the_ipopt_optimum_on_random_problems():
    """Bug caught: SQP agreeing on the hand-made examples only (random shapes, spins, targets and
    restitutions of the compare generator, at their discretised hit times)."""
    planned = 0
    for P in random_problems(40, 11):
        d = solve(P, "discretised")
        if not d.ok:
            continue
        _agree(P, hit_time=d.t_hit)
        planned += 1
    assert planned >= 8   # the generator plans roughly a third of its throws


def _failing_sqp(monkeypatch, max_iter=1):
    monkeypatch.setitem(_nlp.SQP_OPTIONS, "max_iter", max_iter)
    _nlp.build.cache_clear()


def test_forced_sqp_failure_falls_back_to_the_ipopt_optimum(monkeypatch):
    """SQP allowed one iteration cannot converge: every start falls back to Ipopt, and the result
    is Ipopt's own optimum (computed with Ipopt alone before SQP was crippled). Bug caught: a
    fall-back that keeps SQP's unconverged point, returns the discretised start, or crashes."""
    P = default_problem()
    reference = solve(P, "nlp", hit_time=0.39, solver="ipopt")
    used = []
    real = _solve.solve_once
    monkeypatch.setattr(_solve, "solve_once", lambda pr, built, *a, **k: used.append(built.solver_name)
                        or real(pr, built, *a, **k))
    _failing_sqp(monkeypatch)
    try:
        r = solve(P, "nlp", hit_time=0.39, solver="sqp")
    finally:
        _nlp.build.cache_clear()
    assert reference.ok and r.ok and r.refinement == "refined"
    assert r.solver == "Ipopt" and r.solver_status == "Solve_Succeeded"
    assert abs(r.energy - reference.energy) <= ENERGY_TIE
    assert used[0] == "sqp" and "ipopt" in used


def test_sqp_ending_above_its_start_falls_back_to_ipopt(monkeypatch):
    """A start whose energy (and cost) lies below anything SQP can reach (as if SQP had ended at a worse
    local minimum than its own start): Ipopt runs from the same start. Bug caught: a fall-back
    rule that looks only at SQP's success flag."""
    P = default_problem()
    starts = _solve.collect_starts(P, [evaluate(P, [0.39])], "best", free_time=False)
    low = replace(starts[0], energy=-1e9, cost=-1e9)   # the rule compares the selection's cost
    used = []
    real = _solve.solve_once
    monkeypatch.setattr(_solve, "solve_once", lambda pr, built, *a, **k: used.append(built.solver_name)
                        or real(pr, built, *a, **k))
    plan, failures, _ = _solve.solve_start(P, low, False, "nlp", solver="sqp")
    assert used == ["sqp", "ipopt"] and plan is not None and plan.ok and not failures
    used.clear()
    plan2, _, _ = _solve.solve_start(P, starts[0], False, "nlp", solver="sqp")
    assert used == ["sqp"] and abs(plan2.energy - plan.energy) <= ENERGY_TIE   # no fall-back needed


def test_a_casadi_error_in_sqp_is_a_status_and_ipopt_still_answers(monkeypatch):
    """The SQP solver raises (as CasADi does on NaN in a function it evaluates): the start falls
    back to Ipopt and the plan is Ipopt's optimum. Bug caught: an exception escaping the
    planner, or the start being dropped."""
    P = default_problem()
    reference = solve(P, "nlp", hit_time=0.39, solver="ipopt")
    real_build = _nlp.build

    def broken(st, solver="ipopt"):
        b = real_build(st, solver)
        if solver != "sqp":
            return b

        def fail(**_):
            raise RuntimeError("Error in Function::call for 'hit_state_sqp': NaN detected")
        return replace(b, solver=fail)
    monkeypatch.setattr(_solve, "build", broken)
    r = solve(P, "nlp", hit_time=0.39, solver="sqp")
    assert r.ok and r.solver == "Ipopt" and abs(r.energy - reference.energy) <= ENERGY_TIE


def test_both_solvers_failing_is_a_status_not_a_crash(monkeypatch):
    """SQP and Ipopt both stopped after one iteration and no start verifying: a SOLVER_FAILED
    plan naming the solvers' statuses. Bug caught: an exception or an OK plan from an
    unconverged point."""
    monkeypatch.setitem(_nlp.IPOPT_OPTIONS, "ipopt", {**_nlp.IPOPT_OPTIONS["ipopt"], "max_iter": 1})
    monkeypatch.setattr(_solve, "_best_start", lambda *a: None)   # as if no start verified
    _failing_sqp(monkeypatch)
    try:
        r = solve(default_problem(), "nlp", hit_time=0.39, solver="sqp")
    finally:
        _nlp.build.cache_clear()
    assert r.status is Status.SOLVER_FAILED and not r.ok
    assert "Ipopt: Maximum_Iterations_Exceeded" in r.reason and "sqpmethod" in r.reason
    assert math.isnan(r.energy)


@pytest.mark.parametrize("planner", ["nlp", "nlp-free-time"])
def test_an_unknown_solver_is_an_option_error(planner):
    """Bug caught: a misspelt solver silently running the default one."""
    with pytest.raises(PlannerError, match=r"option solver = 'snopt': must be one of sqp, ipopt"):
        solve(default_problem(), planner, solver="snopt")


def test_free_time_agrees_with_ipopt_on_the_default_problem():
    """Bug caught: the solver option reaching the fixed-time NLP but not the free-time one (or
    the free-time NLP's SQP stopping elsewhere)."""
    ip = solve(default_problem(), "nlp-free-time", solver="ipopt")
    sq = solve(default_problem(), "nlp-free-time", solver="sqp")
    assert ip.ok and sq.ok and abs(sq.energy - ip.energy) <= ENERGY_TIE
    assert ip.solver == "Ipopt"


def test_the_cli_offers_the_formulations_solvers_and_starts():
    """--solver and --starts are declared by the planners (their Options' metadata), so every
    subcommand that plans offers exactly formulations._nlp.SOLVERS and START_STRATEGIES (bugs
    caught: a solver added to SOLVERS that --solver refuses; a list kept in the CLI drifting)."""
    from bat_opt.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for command in ("solve", "export", "compare", "simulate", "sweep"):
        actions = {a.dest: a for a in sub.choices[command]._actions}
        assert tuple(actions["solver"].choices) == tuple(_nlp.SOLVERS), command
        assert tuple(actions["starts"].choices) == tuple(_solve.START_STRATEGIES), command


def test_building_the_sqp_solver_prints_nothing(capfd):
    """qpOASES prints a copyright banner from C when its solver is made. Bug caught: that banner
    on stdout ahead of ``bat-opt solve --json``'s object (the JSON no longer parses)."""
    _nlp.build.cache_clear()
    try:
        _nlp.build(_solve.structure(default_problem(), False), "sqp")
    finally:
        _nlp.build.cache_clear()
    out, err = capfd.readouterr()
    assert out == "" and "qpOASES" not in err
