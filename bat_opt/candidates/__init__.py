"""The discretised candidate hit states (Algorithm 1's inner loop) and what is built on them.

One idea per module:

- ``states``: the elimination bookkeeping (:data:`CONDITIONS`, :func:`deepest_failure`), the
  surviving :class:`States` and their energy; ``plans``: a candidate as a Plan;
- ``pipeline``: :func:`evaluate`, the contacts at each hit time and the reachability test, then
  the problem's contact law's family: ``frictionless`` (the paper's pipeline) or ``coulomb``
  (friction's slide lines and slip-change points), on the shared ``steps`` (inverse kinematics,
  the velocity step);
- ``spread``: the expected squared miss of candidates; ``selection``: the choice among them
  (minimum energy, robust);
- ``hit_times``: Algorithm 1's hit-time grid and its chunks.

The names below are the layer's surface; the planners import them from here.
"""

from bat_opt.candidates.states import (CONDITIONS, FAMILIES, States, deepest_failure, family, register_family,
                                       removed_summary, state_energy)
from bat_opt.candidates.plans import state_plan
from bat_opt.candidates.pipeline import evaluate
from bat_opt.candidates.spread import miss_numbers, squared_miss, state_squared_miss
from bat_opt.candidates.selection import (ROBUST_RATES, plan_cost, robust_rates, robust_score, search, start_cost)
from bat_opt.candidates.hit_times import contacts_per_time, scan_times, time_chunks

__all__ = ["CONDITIONS", "FAMILIES", "States", "deepest_failure", "family", "register_family", "removed_summary",
           "state_energy", "state_plan", "evaluate", "miss_numbers", "squared_miss", "state_squared_miss",
           "ROBUST_RATES", "plan_cost", "robust_rates", "robust_score", "search", "start_cost",
           "contacts_per_time", "scan_times", "time_chunks"]
