"""Formulation 2, ``nlp-free-time``: the hit state with the hit time itself a decision variable.

t lies between the earliest time the budget allows and the time the object leaves reach (the
window Algorithm 1 scans); the object's state at t is the drag-free flight written on symbols
(bat_opt.model.flight.flight_state). Starts: the best discretised candidate of each discrete
choice over every scanned hit time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from bat_opt.candidates import evaluate, scan_times
from bat_opt.planners.base import get_planner, options_error, register

from formulations._solve import START_STRATEGIES, best_of, initial_point, prepare, select_starts

NAME = "nlp-free-time"
#: contact samples of the discretised scan that seeds the starts (benchmarks/ measures the
#: trade-off against the default 400)
START_SAMPLES = 150


@dataclass(frozen=True)
class FreeTimeOptions:
    """Options of the free-time NLP."""

    starts: str = "branches"           #: multi-start strategy: "best" | "branches" | "all"
    samples: int | None = START_SAMPLES  #: contact samples of the starts' scan (None: the problem's)

    def __post_init__(self):
        if self.starts not in START_STRATEGIES:
            raise options_error(NAME, "starts", self.starts, "must be one of " + ", ".join(START_STRATEGIES))
        if self.samples is not None and not (isinstance(self.samples, int) and self.samples >= 2):
            raise options_error(NAME, "samples", self.samples, "must be an integer >= 2")


def solve(problem, options: FreeTimeOptions | None = None, warm=None):
    """Plan the minimum-energy hit over hit times and states; returns a verified Plan."""
    o = options or FreeTimeOptions()
    t0 = time.perf_counter()
    P = problem if o.samples is None else problem.with_settings(samples=o.samples)
    times, window = scan_times(P)
    min_energy = get_planner("discretised-min-energy")
    if window is None or len(times) == 0:
        return replace(min_energy.solve(P.with_task(hit_time=None)), planner=NAME)
    st = evaluate(P, times)
    idx = select_starts(P, st, o.starts)
    if not idx:
        fail = min_energy.solve(P.with_task(hit_time=None))
        return replace(fail, planner=NAME, solve_time_s=time.perf_counter() - t0)
    t_lo = max(window[0], P.task.planning_latency)
    pts = [initial_point(P, st, i, free_time=True) for i in idx]
    return best_of(P, pts, True, NAME, t_bounds=(t_lo, window[1]), t_start=t0)


class FreeTimePlanner:
    name = NAME
    Options = FreeTimeOptions
    warm_start = False
    fixed_time = False
    incremental_scan = False
    compares_with = ("discretised", "discretised-min-energy")

    @staticmethod
    def solve(problem, options=None, warm=None):
        return solve(problem, options, warm)

    @staticmethod
    def prepare(problem) -> None:
        prepare(problem, free_time=True)


PLANNER = register(FreeTimePlanner())
