"""The paper's discretised minimum-energy planner (Sec. III-E, Algorithm 1).

Algorithm 1 scans hit times from the earliest the swing allows (bat_opt.candidates.scan_times);
at each it evaluates the candidate states (bat_opt.candidates.evaluate) and, with the policy
"earliest", plans at the first hit time with enough feasible states; "min-energy" takes the
minimum over the whole scan. The plan is the minimum-energy state (or with ``[planner] selection =
"robust"`` the state of least E + w E[m^2], docs/model.md, sec. 13), re-simulated and checked by
bat_opt.verify.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from tqdm import tqdm

from bat_opt.candidates import deepest_failure, evaluate, removed_summary, scan_times, search, state_plan, time_chunks
from bat_opt.plan import Plan, Status
from bat_opt.planners.base import options_error, progress_delay, register
from bat_opt.problem import POLICIES, Problem
from bat_opt.verify import verify_plan

PLANNER = "discretised"
#: hit times the earliest-time scan evaluates at once: it stops at the first chunk with a plan
EARLIEST_CHUNK = 16


def _reason(removed_total: dict, contacts_total: int, status: Status) -> str:
    head = {
        Status.UNREACHABLE: "no sampled contact with n_x > 0 is within reach (19)",
        Status.TASK_CONDITION: "no reachable contact satisfies the task conditions (13), (14)",
        Status.JOINT_RANGE: "no contact has an arm pose inside the joint ranges with the contact on the bat (18), "
                            "in the Theta_2 branch the swing runs in",
        Status.NO_FEASIBLE_VELOCITY: "feasible poses exist, but no theta1_dot satisfies (26), (31) and Omega",
        Status.FOLLOW_THROUGH: "feasible states exist, but after none of them can the arm brake to rest inside Theta",
    }[status]
    return f"{head} ({contacts_total} contact samples; removed: {removed_summary(removed_total) or 'none'})"


def plan(problem: Problem, hit_time: float | None = None, policy: str | None = None,
         max_hit_times: int | None = None, scan_from: float = 0.0) -> Plan:
    """Plan a hit: at ``hit_time`` (or the problem's), else by scanning as Algorithm 1 does.

    ``max_hit_times`` and ``scan_from`` bound a scan to that many hit times from ``scan_from`` on
    (the closed loop spreads Algorithm 1's inner loop over camera frames this way).
    """
    t_start = time.perf_counter()
    P = problem
    hit_time = P.task.hit_time if hit_time is None else hit_time
    stop_at_first = POLICIES.lookup(policy or P.planner.policy).first   # Algorithm 1: the first hit time with a plan

    def fail(status, reason, removed=None, scanned=0):
        return Plan.failed(P, PLANNER, status, reason, eliminated={k: int(v) for k, v in (removed or {}).items()},
                           t_hit=float(hit_time) if hit_time is not None else float("nan"),
                           hit_times_scanned=scanned, solve_time_s=time.perf_counter() - t_start)

    if hit_time is not None:
        if hit_time <= P.task.planning_latency:
            return fail(Status.NO_TIME, f"hit time {hit_time} s leaves no time to swing: it must exceed "
                                        f"tau_p = {P.task.planning_latency} s (30)")
        times = np.array([float(hit_time)])
        chunks = [times]
    else:
        times, window = scan_times(P)
        if window is None:
            return fail(Status.OUT_OF_REACH, "the object never comes within reach of the bat "
                                             f"({P.arm.reach:.3f} m from J1 plus the object's size)")
        if len(times) == 0:
            return fail(Status.NO_TIME, f"the object leaves reach at t = {window[1]:.3f} s, before the "
                                        f"swing could start (tau_p = {P.task.planning_latency} s)")
        if max_hit_times is not None:
            times = times[times >= scan_from - 1e-12][:max_hit_times]
            if len(times) == 0:
                return fail(Status.NO_TIME, f"no hit time left to scan after t = {scan_from:.3f} s")
        chunks = time_chunks(P, times, EARLIEST_CHUNK if stop_at_first else None)

    removed_total: dict = {}
    contacts_total = 0
    scanned = 0
    best = None    # (states, index, energy, cost, theta1_dot)
    if len(chunks) > 1:   # a bar only where there is progress to show (and no cost on one hit time)
        chunks = tqdm(chunks, desc="hit times", unit="chunk", delay=progress_delay(), disable=None, leave=False)
    for chunk in chunks:
        st = evaluate(P, chunk)
        contacts_total += st.contacts * len(chunk)
        good = st.per_time() >= P.planner.min_feasible
        if good.any():
            if stop_at_first:
                first = int(np.argmax(good))
                pick = st.feasible & (st.ti == first)
            else:
                pick = st.feasible & good[st.ti]
            # what the problem's selection minimises over the picked states and their rates
            cost, rate, E = search(P, st, pick)
            i = int(np.argmin(cost))
            if best is None or cost[i] < best[3]:   # ties keep the earlier chunk, as one argmin would
                best = (st, i, float(E[i]), float(cost[i]), float(rate[i]))
            if stop_at_first:
                # Algorithm 1 stops at the first usable hit time: the count is the scan's, not the chunk's
                scanned += first + 1
                break
        scanned += len(chunk)
        if best is None or best[0] is not st:
            for name, v in st.removed.items():
                removed_total[name] = removed_total.get(name, 0) + int(np.sum(v))
    if best is not None:
        st, i = best[:2]
        removed_total = {name: int(np.asarray(v)[st.ti[i]]) if np.ndim(v) else int(v)   # at the chosen time
                         for name, v in st.removed.items()}

    if best is None:
        if hit_time is not None:
            x, y = P.flight.at(hit_time)[:2]
            if np.hypot(x, y) > P.reach_radius:
                return fail(Status.OUT_OF_REACH, f"at t = {hit_time} s the object is {np.hypot(x, y):.3f} m "
                                                 f"from J1, beyond the reach of the bat", removed_total, scanned)
        status = deepest_failure(removed_total)
        return fail(status, _reason(removed_total, contacts_total, status), removed_total, scanned)

    st, i, E, _, rate = best
    if rate != st.theta1_dot[i]:     # the robust selection's rate on the state's line (25)
        st = replace(st, theta1_dot=np.where(np.arange(len(st.theta1_dot)) == i, rate, st.theta1_dot))
    result = state_plan(P, st, i, PLANNER, E, eliminated=removed_total,
                        feasible_states=int(st.per_time()[st.ti[i]]), hit_times_scanned=scanned)
    result = verify_plan(P, result)
    return replace(result, solve_time_s=time.perf_counter() - t_start)


@dataclass(frozen=True)
class DiscretisedOptions:
    """Options of the discretised planner (None: the problem's settings)."""

    hit_time: float | None = None     #: plan at this hit time [s] (None: task.hit_time, else scan)
    policy: str | None = None         #: scan policy, "earliest" | "min-energy" (None: planner.policy)
    max_hit_times: int | None = None  #: scan at most this many hit times ...
    scan_from: float = 0.0            #: ... from this time on [s] (the closed loop's slices)

    def __post_init__(self):
        if self.policy is not None and self.policy not in POLICIES:
            raise options_error(PLANNER, "policy", self.policy, "must be one of " + ", ".join(POLICIES))
        if self.hit_time is not None and not math.isfinite(self.hit_time):
            raise options_error(PLANNER, "hit_time", self.hit_time, "must be a finite time [s]")
        if self.max_hit_times is not None and not (isinstance(self.max_hit_times, int) and self.max_hit_times >= 1):
            raise options_error(PLANNER, "max_hit_times", self.max_hit_times, "must be an integer >= 1")
        if not math.isfinite(self.scan_from):
            raise options_error(PLANNER, "scan_from", self.scan_from, "must be finite")


class DiscretisedPlanner:
    """Algorithm 1 with the minimum-energy choice of Sec. III-E (:func:`plan`); ``policy`` is the
    default scan policy of this registration (None: the problem's)."""

    Options = DiscretisedOptions
    warm_start = False
    fixed_time = False
    incremental_scan = True

    def __init__(self, name: str, policy: str | None = None, compares_with: tuple = ()):
        self.name, self.policy, self.compares_with = name, policy, compares_with

    def solve(self, problem: Problem, options: DiscretisedOptions | None = None, warm=None) -> Plan:
        """Plan with :func:`plan` and these options (``warm`` is not used)."""
        o = options or DiscretisedOptions()
        result = plan(problem, hit_time=o.hit_time, policy=o.policy or self.policy, max_hit_times=o.max_hit_times,
                      scan_from=o.scan_from)
        return result if result.planner == self.name else replace(result, planner=self.name)

    def prepare(self, problem: Problem) -> None:
        """Nothing to build."""

    def __repr__(self) -> str:
        return f"DiscretisedPlanner({self.name!r})"


#: the paper's planner: the earliest hit time with a feasible state (Algorithm 1)
DISCRETISED = register(DiscretisedPlanner(PLANNER))
#: the same scan, the minimum energy over every hit time (what the free-time NLP is held to)
DISCRETISED_MIN_ENERGY = register(DiscretisedPlanner("discretised-min-energy", policy="min-energy"))
