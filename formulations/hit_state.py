"""Formulation 1, ``hit_state``: the full hit state at a fixed hit time as an NLP.

The hit time is given (argument or ``task.hit_time``) or chosen as the discretised planner chooses
it (Algorithm 1's earliest usable hit time). Variables, constraints and cost: formulations._nlp.
Starts: formulations._solve (multi-start over the discrete choices, from the discretised
planner's states at that hit time).
"""

from __future__ import annotations

import time

from bat_opt.planners import discretised

from ._solve import best_of, initial_point, select_starts

NAME = "nlp"


def solve(problem, hit_time=None, starts: str = "branches", samples: int | None = None, warm=None,
          max_hit_times=None, scan_from=0.0, **_):
    """Plan the minimum-energy hit at a fixed hit time; returns a verified bat_opt.Plan.

    ``warm``: the ``solver_state`` of a neighbouring solution (a previous frame's plan); it is
    used as the start (with its multipliers) instead of the discretised states when its contact
    choice (vertex) matches, so repeated solves in a closed loop skip the multi-start.
    """
    t0 = time.perf_counter()
    P = problem if samples is None else problem.with_settings(samples=samples)
    t = hit_time if hit_time is not None else P.task.hit_time
    if t is None:
        scan = discretised.plan(P, max_hit_times=max_hit_times, scan_from=scan_from)
        if not scan.ok:
            scan.planner = NAME
            return scan
        t = scan.t_hit
    if warm is not None:
        pts = [(warm["x"], warm["shape_params"], warm["s_bounds"], t)]
        plan = best_of(P, pts, False, NAME, t_start=t0, warm=warm)
        if plan is not None and plan.ok:
            return plan
    st = discretised.evaluate(P, [t])
    idx = select_starts(P, st, starts)
    if not idx:
        fail = discretised.plan(P, hit_time=t)
        fail.planner = NAME
        fail.solve_time_s = time.perf_counter() - t0
        return fail
    pts = [initial_point(P, st, i, free_time=False) for i in idx]
    return best_of(P, pts, False, NAME, t_start=t0)

