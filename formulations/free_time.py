"""Formulation 2, ``free_time``: the hit state with the hit time itself a decision variable.

t lies between the earliest time the budget allows and the time the object leaves reach (the
window Algorithm 1 scans); the object's state at t is the free flight written on symbols
(bat_opt.objects.flight_state). Starts: the best discretised state of each discrete choice over
every scanned hit time.
"""

from __future__ import annotations

import time

from bat_opt.planners import discretised

from ._solve import best_of, initial_point, select_starts

NAME = "nlp-free-time"
#: contact samples of the discretised scan that seeds the starts: on 15 random problems 150
#: samples gave the same optimum as the default 400 in 12.6 ms instead of 22.5 ms (median);
#: 100 lost one problem's optimum
START_SAMPLES = 150


def solve(problem, starts: str = "branches", samples: int | None = START_SAMPLES, **_):
    t0 = time.perf_counter()
    P = problem if samples is None else problem.with_settings(samples=samples)
    times, window = discretised.scan_times(P)
    if window is None or len(times) == 0:
        fail = discretised.plan(P.with_task(hit_time=None), policy="min-energy")
        fail.planner = NAME
        return fail
    st = discretised.evaluate(P, times)
    idx = select_starts(P, st, starts)
    if not idx:
        fail = discretised.plan(P.with_task(hit_time=None), policy="min-energy")
        fail.planner = NAME
        fail.solve_time_s = time.perf_counter() - t0
        return fail
    t_lo = max(window[0], P.task.planning_latency)
    pts = [initial_point(P, st, i, free_time=True) for i in idx]
    return best_of(P, pts, True, NAME, t_bounds=(t_lo, window[1]), t_start=t0)
