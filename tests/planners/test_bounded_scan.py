"""The bounded scan the closed loop runs each frame (``max_hit_times`` hit times from
``scan_from`` on; bat_opt.sim.closed_loop._Planner): with the "earliest" policy it is Algorithm 1
on that slice, with "min-energy" the least cost over the slice, under either selection (the
look-ahead that gives robust selection hit times to choose from in the loop, docs/model.md,
sec. 13). The reference plans at each hit time of the slice on its own (a fixed-hit-time solve)
and takes the first feasible one or the least cost by hand: it shares the candidates with the
scan but none of its slicing, chunking or choosing.

Bugs caught: a slice that starts one hit time late or early, or runs one too long; the policy
ignored in a bounded scan (earliest where the least cost was asked, or the reverse); the robust
cost compared across chunks of hit times with energies instead of E + w E[m^2]; the first chunk's
best kept against a better later chunk (both mutations fail this test; the chunked cases split
the slice two hit times a chunk)."""

import numpy as np
import pytest

from bat_opt.candidates import hit_times
from bat_opt.candidates import contacts_per_time, plan_cost, scan_times
from bat_opt.planners import get_planner
from bat_opt.problem import default_problem, load_problem
from conftest import EXAMPLES

D = get_planner("discretised")


def problems():
    hexagon = load_problem(EXAMPLES / "fig8b_hexagon.toml").with_task(hit_time=None)
    return {"default": default_problem().with_task(hit_time=None), "hexagon": hexagon}


@pytest.mark.parametrize("name", ["default", "hexagon"])
@pytest.mark.parametrize("selection", ["min-energy", "robust"])
@pytest.mark.parametrize("policy", ["earliest", "min-energy"])
@pytest.mark.parametrize("chunked", [False, True])
def test_a_bounded_scan_is_its_policy_over_exactly_its_slice(name, selection, policy, chunked, monkeypatch):
    P = problems()[name].with_settings(selection=selection, policy=policy, samples=120)
    if chunked:   # two hit times a chunk: the choice across chunks is exercised too
        monkeypatch.setattr(hit_times, "MAX_CHUNK_CONTACTS", 2 * contacts_per_time(P))
    times, _ = scan_times(P)
    singles = [(t, D.solve(P, D.Options(hit_time=float(t)))) for t in times]
    feasible = [i for i, (_, p) in enumerate(singles) if p.ok]
    assert len(feasible) >= 6, "the case must have feasible hit times to choose between"
    checked = 0
    # slices that start before, at and inside the feasible hit times, of a few lengths
    for start in (feasible[0] - 3, feasible[0], feasible[0] + 2, (feasible[0] + feasible[-1]) // 2):
        for k in (1, 4, 9):
            lo = max(start, 0)
            window = singles[lo:lo + k]
            ok = [(t, p) for t, p in window if p.ok]
            plan = D.solve(P, D.Options(max_hit_times=k, scan_from=float(times[lo])))
            assert plan.ok == bool(ok)
            if not ok:
                continue
            if policy == "earliest":
                t_ref, ref = ok[0]
            else:
                t_ref, ref = min(ok, key=lambda tp: plan_cost(P, tp[1]))
                costs = sorted(plan_cost(P, p) for _, p in ok)
                if len(costs) > 1 and costs[1] - costs[0] < 1e-9:
                    continue   # a tie: either hit time is right
            assert plan.t_hit == pytest.approx(float(t_ref), abs=1e-12)
            assert plan_cost(P, plan) == pytest.approx(plan_cost(P, ref), abs=1e-9)
            np.testing.assert_allclose(plan.theta_dot, ref.theta_dot, atol=1e-9)
            checked += 1
    assert checked >= 6
