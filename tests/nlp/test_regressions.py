"""Problems of ``bat-opt compare --random 3000 --seed 77`` on which the NLPs once returned less
than the discretised planner: Ipopt stopping at Maximum_Iterations_Exceeded (477, 1381, 2393), a
converged point failing the checks by 5 cm (2306), the free-time NLP failing where the discretised
planner found a plan (259, 424, 2468) or ending above its earliest-time plan (621, 736, 2203, 2371,
2725). Problem 424's target lay within the bat's reach, which is no longer a problem: the generator
now moves such targets out, and the discretised planner has no plan for the moved one. Catches: an
NLP that returns its solver's point even when a verified start is better."""

import pytest

from bat_opt import solve
from bat_opt.analysis.random_problems import random_problems
from bat_opt.analysis.compare import ENERGY_TIE

PROBLEMS = {k: P for k, P in enumerate(random_problems(2726, 77, version=1))}


@pytest.mark.parametrize("k", [477, 1381, 2393, 2306])
def test_nlp_is_never_worse_than_the_discretised_planner(k):
    P = PROBLEMS[k]
    d = solve(P, "discretised")
    assert d.ok, d.reason
    n = solve(P, "nlp", hit_time=d.t_hit)
    assert n.ok, n.reason
    assert n.energy <= d.energy + ENERGY_TIE
    assert n.refinement in ("refined", "start kept") and n.solver_status


@pytest.mark.parametrize("k", [259, 2468, 621, 736, 2203, 2371, 2725])
def test_free_time_is_never_worse_than_the_earliest_plan(k):
    P = PROBLEMS[k]
    d = solve(P, "discretised")
    assert d.ok, d.reason
    f = solve(P, "nlp-free-time")
    assert f.ok, f.reason
    assert f.energy <= d.energy + ENERGY_TIE
