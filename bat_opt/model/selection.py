"""How a hit state is chosen among the feasible ones: the selections and their registry (the
problem's ``[planner] selection``).

A selection says what is minimised over the feasible hit states, as a function ``score`` of each
state's energy E [J], its expected squared miss at the target E[m^2] [m^2] (bat_opt.model.spread)
and the problem's weight w [J/m^2], and whether it needs the uncertainty at all
(``uses_uncertainty``: the closed loop then hands the filter's covariance to the planner, and the
NLPs' cost carries the w E[m^2] term):

- ``min-energy``: the paper's choice (Sec. III-E), E;
- ``robust``: E + w E[m^2] (docs/model.md, sec. 13); a state whose miss cannot be linearised
  (NaN) scores +inf.

The discretised planner's search over each state's feasible rates is registered per selection
in bat_opt.candidates.selection. A new selection is a :class:`Selection` passed to
:func:`register_selection` here and its search registered there with
``bat_opt.candidates.selection.register_search`` (docs/architecture.md has the recipe).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from bat_opt.registry import Registry


@dataclass(frozen=True)
class Selection:
    """One way to choose among feasible hit states (module docstring)."""

    name: str
    #: (energy [J], squared miss [m^2], weight [J/m^2]) -> what is minimised [J]; numpy
    score: Callable
    uses_uncertainty: bool
    summary: str = ""


#: name -> Selection, in registration order
SELECTIONS: Registry = Registry("selection")


def register_selection(sel: Selection) -> Selection:
    """Make ``sel`` available under ``sel.name`` (``[planner] selection``, ``--selection``)."""
    return SELECTIONS.register(sel.name, sel)


def selection(name: str) -> Selection:
    """The registered selection ``name``; an unknown name is an InvalidArgument naming the known ones."""
    return SELECTIONS.lookup(name)


def robust_score(energy, squared, weight):
    """E + w E[m^2] [J] of energies [J] and expected squared misses [m^2] with weight w [J/m^2];
    +inf where the miss could not be linearised (NaN)."""
    score = np.asarray(energy, dtype=float) + weight * np.asarray(squared, dtype=float)
    return np.where(np.isnan(score), np.inf, score)


MIN_ENERGY = register_selection(Selection(
    "min-energy", lambda energy, squared, weight: energy, uses_uncertainty=False,
    summary="the paper's minimum-energy hit state (Sec. III-E)"))
ROBUST = register_selection(Selection(
    "robust", robust_score, uses_uncertainty=True,
    summary="the least E + w E[m^2], the energy plus the weighted expected squared miss (docs/model.md, sec. 13)"))
