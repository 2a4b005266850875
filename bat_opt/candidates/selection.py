"""The selection among a chunk's candidate states, per selection (bat_opt.model.selection): what
the discretised planner minimises over the feasible states and their rates, what ranks the NLPs'
starts, and a plan's cost.

- ``min-energy``: each state at its minimum-energy feasible rate, by E;
- ``robust``: E + w E[m^2] over the feasible set, each state's minimum-energy rate and
  :data:`ROBUST_RATES` rates across its feasible interval (:func:`robust_rates`); where no
  state's miss can be linearised the energy decides.

A new selection registers its search here with :func:`register_search` under its name.
"""

from __future__ import annotations

import numpy as np

from bat_opt.candidates.spread import state_squared_miss
from bat_opt.candidates.states import States, state_energy
from bat_opt.registry import Registry
from bat_opt.model import arm as arm_model
from bat_opt.model import selection as model_selection
from bat_opt.plan import Plan
from bat_opt.problem import Problem


#: theta1_dot samples across each state's feasible interval [eta_a, eta_b] (ends included) that
#: the robust selection scores besides the minimum-energy rate
ROBUST_RATES = 5


def robust_rates(problem: Problem, st: States, idx):
    """The robust selection over the feasible set of the states ``idx``: each state's
    minimum-energy theta1_dot and :data:`ROBUST_RATES` rates evenly across its feasible interval
    [eta_a, eta_b] (on its line (25), so every one satisfies the same constraints), scored by
    :func:`robust_score`. Returns (the best rate [rad/s], its energy [J], its score [J]) per state.

    Only states whose minimum energy is below the best score at the minimum-energy rates are
    scored at the other rates: E is least at the minimum-energy rate and w E[m^2] >= 0, so no
    other rate of the rest can win (their returned rate is the minimum-energy one)."""
    P = problem
    idx = np.atleast_1d(np.asarray(idx, dtype=int))
    rate = st.theta1_dot[idx].copy()
    E = state_energy(P, st, idx)
    score = robust_score(P, E, state_squared_miss(P, st, idx))
    if not len(idx):
        return rate, E, score
    some = np.nonzero((E < np.min(score)) & (st.eta_b[idx] > st.eta_a[idx]))[0]
    if len(some):
        frac = np.linspace(0.0, 1.0, ROBUST_RATES)
        sub = idx[some]
        rates = st.eta_a[sub, None] + (st.eta_b - st.eta_a)[sub, None] * frac
        rep_ = np.repeat(sub, ROBUST_RATES)
        flat = rates.ravel()
        Er = arm_model.energy(P.arm, st.theta1[rep_], st.theta2[rep_], flat, st.lam1[rep_] + st.lam2[rep_] * flat,
                              P.model.energy, P.model.gravity).reshape(rates.shape)
        sr = robust_score(P, Er, state_squared_miss(P, st, rep_, flat).reshape(rates.shape))
        j = np.argmin(sr, axis=1)
        k = np.arange(len(sub))
        better = sr[k, j] < score[some]   # ties keep the minimum-energy rate
        w = some[better]
        rate[w], E[w], score[w] = rates[k, j][better], Er[k, j][better], sr[k, j][better]
    return rate, E, score


def robust_score(problem: Problem, energy, squared):
    """The robust cost E + w E[m^2] [J] (docs/model.md, sec. 13) of energies [J] and expected
    squared misses [m^2] under the problem's weight; a state whose miss cannot be linearised (NaN)
    scores +inf."""
    return model_selection.robust_score(energy, squared, problem.uncertainty.weight)


def plan_cost(problem: Problem, plan: Plan) -> float:
    """What the problem's selection minimises, for a plan: E [J] ("min-energy"), or
    E + w spread^2 [J] ("robust"); +inf for a robust plan without a spread."""
    sel = model_selection.selection(problem.planner.selection)
    if not sel.uses_uncertainty:
        return plan.energy
    return float(sel.score(plan.energy, plan.spread ** 2, problem.uncertainty.weight))


def start_cost(problem: Problem, st: States, idx, energy):
    """The cost that ranks the states ``idx`` (with energies ``energy`` [J]) as NLP starts: the
    selection's score where it uses the uncertainty and some energy is finite, else the energy."""
    sel = model_selection.selection(problem.planner.selection)
    if not sel.uses_uncertainty or not np.isfinite(energy).any():
        return energy
    return sel.score(energy, state_squared_miss(problem, st, idx), problem.uncertainty.weight)


def _min_energy_search(problem: Problem, st: States, pick):
    """Each picked state at its minimum-energy feasible rate: (cost, rate, E), cost = E (+inf
    where not picked)."""
    E = np.where(pick, state_energy(problem, st), np.inf)
    return E, st.theta1_dot, E


def _robust_search(problem: Problem, st: States, pick):
    """The robust cost over the feasible set, rates across each state's feasible interval included
    (docs/model.md, sec. 13); the energy decides (:func:`_min_energy_search`) where no state's miss
    can be linearised."""
    by_energy = _min_energy_search(problem, st, pick)
    cost, rate, E = np.full(len(pick), np.inf), st.theta1_dot.copy(), by_energy[2].copy()
    where = np.nonzero(pick)[0]
    rate[where], E[where], cost[where] = robust_rates(problem, st, where)
    return (cost, rate, E) if np.isfinite(cost).any() else by_energy


#: selection name -> (problem, states, pick mask) -> (cost [J], theta1_dot [rad/s], E [J]) per state
SEARCHES = Registry("selection", "the discretised planner has no search for it (it has {known})")


def register_search(name: str, fn) -> None:
    """The discretised planner's search of the selection ``name`` (bat_opt.model.selection)."""
    SEARCHES.register(name, fn)


register_search("min-energy", _min_energy_search)
register_search("robust", _robust_search)


def search(problem: Problem, st: States, pick):
    """(cost, rate, E) of every state of ``st`` under the problem's selection (+inf cost where
    ``pick`` is False): the discretised planner takes the least cost."""
    name = model_selection.selection(problem.planner.selection).name
    return SEARCHES.lookup(name)(problem, st, pick)
