"""The candidates' bookkeeping: which condition removed how many, the surviving candidate states
(:class:`States`) and their energy (a candidate as a Plan: bat_opt.candidates.plans).

Every stage of the pipeline (bat_opt.candidates.pipeline) counts what it removes under one of
:data:`CONDITIONS`, in the order the conditions are applied; the status of a failed plan is the
last condition that removed anything (:func:`deepest_failure`). The contact law's candidate
families (bat_opt.candidates.frictionless, bat_opt.candidates.coulomb) register here under the
law's name (bat_opt.model.impact_models.CONTACT_LAWS).
"""

from __future__ import annotations


from dataclasses import dataclass

import numpy as np

from bat_opt.registry import Registry
from bat_opt.model import arm as arm_model
from bat_opt.plan import Status
from bat_opt.problem import Problem

#: elimination counts, in the order the conditions are applied, with the unit each counts
CONDITIONS = {
    "n_x > 0": ("contacts", Status.UNREACHABLE),
    "(19) reachability": ("contacts", Status.UNREACHABLE),
    "(13) real root of (12)": ("contacts", Status.TASK_CONDITION),
    "(14) v_bn > v_on, flight time > 0": ("contacts", Status.TASK_CONDITION),
    "Theta_1": ("configurations", Status.JOINT_RANGE),
    "(18) bat length": ("configurations", Status.JOINT_RANGE),
    "Theta_2": ("configurations", Status.JOINT_RANGE),
    "friction: no impact mode reaches the target": ("configurations", Status.TASK_CONDITION),
    "(26), (31), Omega: no theta1_dot": ("states", Status.NO_FEASIBLE_VELOCITY),
    "follow-through leaves Theta": ("states", Status.FOLLOW_THROUGH),
}


def deepest_failure(removed: dict) -> Status:
    """The status of the last condition (in :data:`CONDITIONS` order) that removed anything, from
    removal counts by condition: how far the best candidate got."""
    status = Status.UNREACHABLE
    for name, (_, st) in CONDITIONS.items():
        if int(removed.get(name, 0)):
            status = st
    return status


def removed_summary(removed: dict) -> str:
    """The removal counts by condition as text, "name: count what, ..." ("" if none removed)."""
    return ", ".join(f"{name}: {int(v)} {CONDITIONS[name][0]}" for name, v in removed.items() if int(v))


@dataclass(kw_only=True)
class States:
    """Every candidate state that survived to the velocity step, flattened, at hit times t (built
    by keyword: 26 arrays of the same length are too easy to pass in the wrong order)."""

    times: np.ndarray           # (T,) the hit times evaluated
    removed: dict               # condition -> (T,) counts
    contacts: int               # contact samples per hit time
    ti: np.ndarray              # (S,) index into times
    branch: np.ndarray          # (S,) index into the branches evaluated
    config: np.ndarray          # (S,) 0: theta1 = alpha + beta, 1: alpha - beta, (20)
    root: np.ndarray            # (S,) which root of (12)
    px: np.ndarray; py: np.ndarray; nx: np.ndarray; ny: np.ndarray
    rx: np.ndarray; ry: np.ndarray; s: np.ndarray
    theta1: np.ndarray; theta2: np.ndarray; a: np.ndarray
    c: np.ndarray; flight_time: np.ndarray; v_bn: np.ndarray
    lam1: np.ndarray; lam2: np.ndarray
    theta1_dot: np.ndarray; eta_a: np.ndarray; eta_b: np.ndarray
    eta_c: np.ndarray
    #: (S,) the impact mode of each state, an index into bat_opt.model.friction.NLP_MODES (-1: frictionless)
    mode: np.ndarray | None = None

    def __post_init__(self):
        if self.mode is None:
            self.mode = np.full(len(self.theta1), -1, dtype=int)

    @property
    def feasible(self):
        """Which candidates have a feasible theta1_dot, (S,) bool."""
        return np.isfinite(self.theta1_dot)

    def per_time(self, mask=None):
        """Feasible candidates (or those of ``mask``) per hit time, (T,) int."""
        m = self.feasible if mask is None else mask
        return np.bincount(self.ti[m], minlength=len(self.times))


def count_removed(removed, name, mask, ti_of=None, T=None):
    """Add the per-time count of ``mask`` (True = removed) to removed[name].

    ``mask`` has shape (T, ...) or, for compressed candidates, (N, ...) with time index ti_of.
    """
    per_row = mask.sum(axis=tuple(range(1, mask.ndim))) if mask.ndim > 1 else mask.astype(int)
    if ti_of is not None:
        per_row = np.bincount(ti_of, weights=per_row, minlength=T).astype(int)
    removed[name] = removed.get(name, 0) + per_row


#: contact law name -> its candidate family: (problem, times, branches, velocities, removed,
#: flight (x, y, vx, vy, w), contacts (px, py, nx, ny, rx, ry, s), reachable mask) -> States
FAMILIES = Registry("contact law", "the discretised planner has no candidates for it (it has {known})")


def register_family(law: str):
    """Decorator: the candidate family of the contact law ``law`` (after the contacts and the
    reachability test, the rest of the pipeline for that law)."""
    return lambda fn: FAMILIES.register(law, fn)


def family(law: str):
    """The candidate family registered for the contact law ``law``."""
    return FAMILIES.lookup(law)


def state_energy(problem: Problem, st: States, idx=slice(None)):
    """E of the states (at their feasible theta1_dot), optionally of a subset ``idx``."""
    th1d = st.theta1_dot[idx]
    th2d = st.lam1[idx] + st.lam2[idx] * th1d
    return arm_model.energy(problem.arm, st.theta1[idx], st.theta2[idx], th1d, th2d,
                            problem.model.energy, problem.model.gravity)
