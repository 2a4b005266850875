"""Formulation 1, ``nlp``: the full hit state at a fixed hit time as an NLP (CasADi: sqpmethod or Ipopt).

The hit state (contact s, theta, theta_dot, tau, tau1, tau2) at a given hit time is the
minimum-energy point of the constraints (16)-(18), (12)-(14), (25)-(31) (formulations._nlp).
The hit time is given (option or ``task.hit_time``) or chosen as the discretised planner
chooses it (Algorithm 1's earliest usable hit time). Starts: one per discrete choice, from the
discretised candidates at that hit time (formulations._solve).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

from bat_opt.model.impact_models import contact_law
from bat_opt.candidates import evaluate
from bat_opt.planners.base import get_planner, options_error, register

from formulations._nlp import DEFAULT_SOLVER, SOLVER_OPTION
from formulations._solve import STARTS_OPTION, check_nlp_options, Start, best_of, collect_starts, frictionless_start, prepare

NAME = "nlp"


@dataclass(frozen=True)
class HitStateOptions:
    """Options of the fixed-time NLP."""

    hit_time: float | None = None      #: solve at this hit time [s] (None: task.hit_time, else the scan's)
    #: multi-start strategy: "best" | "branches" | "all"
    starts: str = field(default="branches", metadata=STARTS_OPTION)
    #: "sqp" (sqpmethod, Ipopt where it fails) | "ipopt" (Ipopt alone)
    solver: str = field(default=DEFAULT_SOLVER, metadata=SOLVER_OPTION)
    samples: int | None = None         #: contact samples of the starts' discretisation (None: the problem's)
    max_hit_times: int | None = None   #: when scanning for the hit time: at most this many ...
    scan_from: float = 0.0             #: ... from this time on [s]

    def __post_init__(self):
        check_nlp_options(NAME, self)
        if self.hit_time is not None and not math.isfinite(self.hit_time):
            raise options_error(NAME, "hit_time", self.hit_time, "must be a finite time [s]")


def solve(problem, options: HitStateOptions | None = None, warm=None):
    """Plan the minimum-energy hit at a fixed hit time; returns a verified bat_opt.plan.Plan.

    ``warm``: the ``solver_state`` of a neighbouring solution (a previous frame's plan); it is
    used as the start (with its multipliers) instead of the discretised states when its contact
    choice (vertex) matches, so repeated solves in a closed loop skip the multi-start.
    """
    o = options or HitStateOptions()
    t0 = time.perf_counter()
    P = problem if o.samples is None else problem.with_settings(samples=o.samples)
    t = o.hit_time if o.hit_time is not None else P.task.hit_time
    discretised = get_planner("discretised")
    if t is None:
        scan = discretised.solve(P, discretised.Options(max_hit_times=o.max_hit_times, scan_from=o.scan_from))
        if not scan.ok:
            return replace(scan, planner=NAME)
        t = scan.t_hit
    if warm and "x" in warm:     # a plan that was not the NLP's own (its discretised fall-back) has no point
        start = Start(warm["x"], warm["shape_params"], warm["s_bounds"], t, mode=warm.get("mode", -1))
        plan = best_of(P, [start], False, NAME, t_start=t0, warm=warm, solver=o.solver)
        if plan is not None and plan.ok:
            return plan
    starts = collect_starts(P, [evaluate(P, [t])], o.starts, free_time=False)
    if contact_law(P.task.friction).frictional:   # also from the frictionless optimum
        starts += frictionless_start(P, solve(P.with_task(friction=0.0), replace(o, hit_time=t)))
    if not starts:
        fail = discretised.solve(P, discretised.Options(hit_time=t))
        return replace(fail, planner=NAME, solve_time_s=time.perf_counter() - t0)
    return best_of(P, starts, False, NAME, t_start=t0, solver=o.solver)


class HitStatePlanner:
    """The registry's ``nlp``: the hit state at a fixed hit time as one NLP."""
    name = NAME
    Options = HitStateOptions
    warm_start = True
    fixed_time = True
    incremental_scan = True
    compares_with = ("discretised",)

    @staticmethod
    def solve(problem, options=None, warm=None):
        """See :func:`solve`."""
        return solve(problem, options, warm)

    @staticmethod
    def prepare(problem) -> None:
        """Build the fixed-time solvers of this problem's structure."""
        prepare(problem, free_time=False)


PLANNER = register(HitStatePlanner())
