"""nlp-free-time's early exit on infeasible problems (formulations.free_time.RELAXATION): it must
end without solving only where the full multi-start finds nothing either.

The problems are of ``random_problems(1000, 11)``, classified by
benchmarks/free_time_early_exit.py: 697, 562 and 82 have no velocity-feasible state in the
starts' scan, yet the NLP finds a plan (their scans become feasible with the limits 3x, 2x and
1.3x larger); 1 and 2 have no plan and no feasible state even with the limits 10x larger."""

from dataclasses import replace

import pytest

from bat_opt import Status, solve
from bat_opt.analysis.random_problems import random_problems
from bat_opt.candidates import evaluate, scan_times, time_chunks
from formulations import _solve, free_time

PROBLEMS = random_problems(698, 11, version=1)   # the draws the indices name


def _scan_feasible(P, factor=1.0):
    Q = free_time.relaxed(P.with_task(hit_time=None).with_settings(samples=free_time.START_SAMPLES), factor)
    times, _ = scan_times(Q)
    return any(evaluate(Q, ch).feasible.any() for ch in time_chunks(Q, times))


@pytest.mark.parametrize("k", [697, 562, 82])
def test_plans_from_velocity_infeasible_starts_survive_the_early_exit(k):
    """Bug caught: an early exit on "no feasible discretised state" alone, or with too small a
    relaxation: these plans exist only because the NLP moves contact and hit time off the grid."""
    P = PROBLEMS[k]
    assert not _scan_feasible(P)            # the case the early exit looks at
    plan = solve(P, "nlp-free-time")
    assert plan.ok, plan.reason


@pytest.mark.parametrize("k", [1, 2])
def test_an_infeasible_problem_ends_without_a_solve(k, monkeypatch):
    """No solver runs, the status is the discretised scan's own (no feasible velocity), and the
    full multi-start (the early exit disabled) finds no plan either. Bug caught: an early exit
    that drops a plan, or one that still runs the solves."""
    P = PROBLEMS[k]
    assert not _scan_feasible(P, free_time.RELAXATION)
    with monkeypatch.context() as m:
        m.setattr(free_time, "_relaxed_feasible", lambda *a: True)
        full = solve(P, "nlp-free-time")
    assert not full.ok and full.starts >= 1     # the reference did try its starts

    def no_solve(*a, **k):
        raise AssertionError("a solver ran")
    monkeypatch.setattr(_solve, "solve_once", no_solve)
    plan = solve(P, "nlp-free-time")
    assert not plan.ok and plan.status is Status.NO_FEASIBLE_VELOCITY
    assert "no NLP solve was started" in plan.reason and plan.eliminated
    assert plan.planner == "nlp-free-time" and plan.hit_times_scanned > 0


def test_no_early_exit_with_the_follow_through_constraint():
    """The exit was measured without the brake constraint. Bug caught: an exit taken where its
    evidence does not reach."""
    P = PROBLEMS[1].with_settings(brake=True)
    plan = solve(P, "nlp-free-time")
    assert not plan.ok and "no NLP solve was started" not in plan.reason


def test_relaxed_scales_the_limits_only():
    """Bug caught: a relaxation that changes the problem elsewhere (the jerk-limited eps moving
    with Phi, the flight, the task)."""
    P = PROBLEMS[0]
    P = replace(P, model=replace(P.model, swing="jerk-limited"))
    R = free_time.relaxed(P, 10.0)
    assert R.arm.omega == tuple(10 * w for w in P.arm.omega) and R.arm.phi == tuple(10 * d for d in P.arm.phi)
    assert R.swing_eps == pytest.approx(P.swing_eps, rel=1e-15) and P.swing_eps[0] > 0 and R.flight == P.flight and R.task == P.task
    assert R.arm.l1 == P.arm.l1 and R.arm.theta1_range == P.arm.theta1_range
