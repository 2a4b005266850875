"""The discretised scan's choice of hit time, against brute force over the hit-time grid.

Every grid time of bat_opt.candidates.scan_times is planned on its own
(bat_opt.planners.discretised.plan(P, hit_time=t), one hit time, min_feasible = 1, which reports
how many feasible states that hit time has). From those per-time plans, written out here:

* policy "earliest" (Algorithm 1) must hit at the first grid time whose plan exists with at
  least P.planner.min_feasible feasible states, with that time's plan;
* policy "min-energy" must return the lowest energy of those per-time plans, at its hit time.
"""

import numpy as np
import pytest

from bat_opt import default_problem, load_problem
from bat_opt.candidates import scan_times
from bat_opt.plan import Status
from bat_opt.planners import discretised

from conftest import EXAMPLES

PROBLEMS = {
    "default": default_problem(),
    "fig8b_hexagon": load_problem(EXAMPLES / "fig8b_hexagon.toml").with_task(hit_time=None),
    "capsule": load_problem(EXAMPLES / "capsule.toml").with_task(hit_time=None),
}
MIN_FEASIBLE = (1, 2, 3)


@pytest.fixture(scope="module")
def per_time():
    """name -> (grid times, per-time plans with min_feasible = 1)."""
    out = {}
    for name, P in PROBLEMS.items():
        times, window = scan_times(P)
        assert window is not None and len(times) > 10
        one = P.with_settings(min_feasible=1)
        plans = [discretised.plan(one, hit_time=float(t)) for t in times]
        assert not any(p.status is Status.CHECK_FAILED for p in plans), name
        out[name] = (times, plans)
    return out


@pytest.mark.parametrize("m", MIN_FEASIBLE)
@pytest.mark.parametrize("name", PROBLEMS)
def test_earliest_and_min_energy_scans_against_brute_force(per_time, name, m):
    """Bug caught: the feasible-count test of the scan written with '>' for '>=' (a hit time with
    exactly min_feasible feasible states skipped), or an off-by-one in the first usable hit time,
    or a min-energy scan that keeps a chunk's optimum instead of the scan's.

    The scan uses min_feasible = m; the brute force keeps the grid times whose own plan exists
    and reports at least m feasible states."""
    P = PROBLEMS[name].with_settings(min_feasible=m)
    times, plans = per_time[name]
    usable = [k for k, p in enumerate(plans) if p.ok and p.feasible_states >= m]
    early = discretised.plan(P, policy="earliest")
    low = discretised.plan(P, policy="min-energy")
    if not usable:
        # (fig8b_hexagon has at most 2 feasible states at any hit time): no plan, and not a
        # plan that failed its checks
        for plan in (early, low):
            assert not plan.ok and plan.status is not Status.CHECK_FAILED, plan.status
        return

    first = usable[0]
    assert early.ok
    assert early.t_hit == pytest.approx(float(times[first]), abs=1e-12), (early.t_hit, times[first])
    assert early.feasible_states == plans[first].feasible_states
    assert early.energy == pytest.approx(plans[first].energy, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(early.theta, plans[first].theta, atol=1e-12)
    np.testing.assert_allclose(early.theta_dot, plans[first].theta_dot, atol=1e-12)
    assert early.hit_times_scanned == first + 1

    energies = np.array([plans[k].energy for k in usable])
    best = usable[int(np.argmin(energies))]
    assert low.ok
    assert low.energy == pytest.approx(energies.min(), rel=1e-9, abs=1e-12)
    assert low.t_hit == pytest.approx(float(times[best]), abs=1e-12)
    assert low.feasible_states == plans[best].feasible_states >= m


def test_the_grid_exercises_the_threshold(per_time):
    """Bug caught: the feasible-count test written with '>' (then no hit time reports exactly one
    feasible state). Guard for the test above (it can only tell '>' from '>=' where a usable hit time has
    exactly min_feasible feasible states): for each min_feasible the first usable hit time of at
    least one of the problems has exactly that many, and some hit times have fewer (so the
    threshold moves the earliest hit time)."""
    for m in MIN_FEASIBLE:
        exact = []
        for name, (times, plans) in per_time.items():
            usable = [k for k, p in enumerate(plans) if p.ok and p.feasible_states >= m]
            exact.append(bool(usable) and plans[usable[0]].feasible_states == m)
        assert any(exact), m
    counts = [p.feasible_states for _, plans in per_time.values() for p in plans if p.ok]
    assert min(counts) == 1
