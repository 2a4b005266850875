"""Formulation 2, ``nlp-free-time``: the hit state with the hit time itself a decision variable.

t lies between the earliest time the budget allows and the time the object leaves reach (the
window Algorithm 1 scans); the object's state at t is the drag-free flight written on symbols
(bat_opt.model.flight.flight_state). Starts: the best discretised candidate of each discrete
choice over every scanned hit time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from bat_opt.model.impact_models import contact_law
from bat_opt.candidates import deepest_failure, evaluate, removed_summary, scan_times, time_chunks
from bat_opt.plan import Plan
from bat_opt.planners.base import get_planner, register

from formulations._nlp import SOLVER_OPTION
from formulations._solve import STARTS_OPTION, check_nlp_options, best_of, collect_starts, frictionless_start, prepare

NAME = "nlp-free-time"
#: contact samples of the discretised scan that seeds the starts (benchmarks/ measures the
#: trade-off against the default 400)
START_SAMPLES = 150
#: the early exit on infeasible problems: when no discretised state of the starts' scan has a
#: feasible theta1_dot, the scan is repeated with Omega, Phi and the jerk limits multiplied by
#: this factor, and only if that relaxed scan has no feasible state either does the NLP give up
#: without solving. Measured (benchmarks/free_time_early_exit.py) on 2000 random problems (1000
#: each of seeds 11 and 77): the NLP found a plan from velocity-infeasible starts on some of
#: them, and on every one of those the relaxed scan had a feasible state by a factor of 3 at
#: most; with 10 no plan was lost, and three quarters of the problems without a plan exit early.
RELAXATION = 10.0
#: the free-time NLP's default solver: Ipopt alone. sqpmethod reached a verified point below its
#: start on 6 of 161 free-time starts of 120 random problems (seed 11): 105 stopped with
#: Search_Direction_Becomes_Too_Small and 50 at its iteration limit, so Ipopt ran anyway, and
#: benchmarks/speed.py measured no gain (the same plans, 3 of 78 from SQP's point)
SOLVER = "ipopt"


@dataclass(frozen=True)
class FreeTimeOptions:
    """Options of the free-time NLP."""

    #: multi-start strategy: "best" | "branches" | "all"
    starts: str = field(default="branches", metadata=STARTS_OPTION)
    #: "ipopt" (Ipopt alone) | "sqp" (sqpmethod, Ipopt where it fails)
    solver: str = field(default=SOLVER, metadata=SOLVER_OPTION)
    samples: int | None = START_SAMPLES  #: contact samples of the starts' scan (None: the problem's)

    def __post_init__(self):
        check_nlp_options(NAME, self)


def solve(problem, options: FreeTimeOptions | None = None, warm=None):
    """Plan the minimum-energy hit over hit times and states; returns a verified Plan, never
    higher in energy than the discretised planner's earliest-time plan (it is a feasible point of
    this problem: it is one of the starts, and kept if no solver point beats it)."""
    o = options or FreeTimeOptions()
    t0 = time.perf_counter()
    problem = problem.with_task(hit_time=None)
    P = problem if o.samples is None else problem.with_settings(samples=o.samples)
    times, window = scan_times(P)
    if window is None or len(times) == 0:
        return replace(get_planner("discretised-min-energy").solve(P), planner=NAME)
    chunks = [evaluate(P, chunk) for chunk in time_chunks(P, times)]
    # (not with the follow-through constraint: the measurement was without it)
    if not P.planner.brake and not any(st.feasible.any() for st in chunks) and not _relaxed_feasible(P, times):
        return _infeasible(P, chunks, t0)
    starts = collect_starts(P, chunks, o.starts, free_time=True)
    # the paper's plan, at the problem's own sampling
    earliest = get_planner("discretised").solve(problem)
    fallbacks = ()
    if earliest.ok:
        fallbacks = (earliest,)
        starts += collect_starts(problem, [evaluate(problem, [earliest.t_hit])], "best", free_time=True)
    if contact_law(P.task.friction).frictional:   # also from the frictionless optimum
        starts += frictionless_start(P, solve(P.with_task(friction=0.0), o))
    if not starts:
        fail = get_planner("discretised-min-energy").solve(P)
        return replace(fail, planner=NAME, solve_time_s=time.perf_counter() - t0)
    t_lo = max(window[0], P.task.planning_latency)
    return best_of(P, starts, True, NAME, t_bounds=(t_lo, window[1]), t_start=t0, fallbacks=fallbacks,
                   solver=o.solver)


def relaxed(problem, factor: float = RELAXATION):
    """The problem with the arm's velocity, acceleration and jerk limits (Omega, Phi, j)
    multiplied by ``factor`` (the jerk with Phi, so that the jerk-limited swing's eps = Phi / j
    stays as it is)."""
    a = problem.arm
    scale = lambda v: tuple(x * factor for x in v)
    return replace(problem, arm=replace(a, omega=scale(a.omega), phi=scale(a.phi), jerk=scale(a.jerk)))


def _relaxed_feasible(problem, times) -> bool:
    """Whether the discretised scan over ``times`` with the relaxed limits has a feasible state."""
    R = relaxed(problem)
    return any(evaluate(R, chunk).feasible.any() for chunk in time_chunks(R, times))


def _infeasible(problem, chunks, t0) -> Plan:
    """The early exit: the status of the deepest condition the scan's candidates failed (as the
    discretised planner reports it) and the eliminations over the whole window."""
    removed = {}
    for st in chunks:
        for name, v in st.removed.items():
            removed[name] = removed.get(name, 0) + int(np.sum(v))
    contacts = sum(st.contacts * len(st.times) for st in chunks)
    reason = (f"no discretised state in the reach window has a feasible theta1_dot, even with Omega and Phi "
              f"{RELAXATION:g}x larger; no NLP solve was started ({contacts} contact samples; removed: "
              f"{removed_summary(removed)})")
    return Plan.failed(problem, NAME, deepest_failure(removed), reason, eliminated=removed,
                       hit_times_scanned=sum(len(st.times) for st in chunks), solve_time_s=time.perf_counter() - t0)


class FreeTimePlanner:
    """The registry's ``nlp-free-time``: the hit state and the hit time as one NLP."""
    name = NAME
    Options = FreeTimeOptions
    warm_start = False
    fixed_time = False
    incremental_scan = False
    compares_with = ("discretised", "discretised-min-energy")

    @staticmethod
    def solve(problem, options=None, warm=None):
        """See :func:`solve`."""
        return solve(problem, options, warm)

    @staticmethod
    def prepare(problem) -> None:
        """Build the free-time solvers of this problem's structure."""
        prepare(problem, free_time=True, solver=SOLVER)


PLANNER = register(FreeTimePlanner())
