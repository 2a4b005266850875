"""Candidate hit states on a discretisation of the contacts (Sec. III-B to III-E, Algorithm 1).

At each hit time the contacts (22)-(23) are sampled and those failing n_x > 0 or (19) are
removed; the rest is the problem's contact law's candidate family (bat_opt.model.impact_models):
without friction (bat_opt.candidates.frictionless) the contacts failing (13) or (14) are removed,
both arm configurations (20) are solved and kept inside Theta_1, Theta_2 and on the bat (18), and
for each feasible pose and each usable root of (12) the exact feasible set of theta1_dot
(bat_opt.model.swing.velocity_set) is intersected with the minimiser eta_c of E; with Coulomb
friction (bat_opt.candidates.coulomb) the target is reached through the impact modes instead.
:func:`evaluate` returns every surviving candidate (:class:`States`) with the counts each
condition removed; the discretised planner picks its plan from them, the NLPs their starts.
Everything is vectorised over hit times and contacts at once (there is no Python loop over
contacts): numpy, with the velocity step and the inverse kinematics in C where the compiled
kernels of bat_opt.kernels are available (the same model functions, traced by CasADi).
"""

from __future__ import annotations

import numpy as np

from bat_opt.candidates.states import States, count_removed, family
# the contact laws' families: each registers itself on import
from bat_opt.candidates import frictionless, coulomb  # noqa: F401
from bat_opt.model.impact_models import contact_law
from bat_opt.problem import Problem


def evaluate(problem: Problem, times, branches=None, velocities: bool = True) -> States:
    """Run the discretised pipeline at hit times ``times`` (planning starts at t = 0)."""
    P, arm = problem, problem.arm
    times = np.atleast_1d(np.asarray(times, dtype=float))
    branches = (P.branch,) if branches is None else tuple(branches)
    x, y, vx, vy, phi, w = P.flight.at(times)
    shape = P.object.shape
    rx, ry, nx, ny, s = shape.contacts(phi, P.planner.samples, P.planner.vertex_normals)
    col = lambda v: v[:, None]
    px, py = col(x) + rx, col(y) + ry
    removed: dict = {}

    ok_n = nx > 0
    count_removed(removed, "n_x > 0", ~ok_n)
    ok_reach = ok_n & (np.abs(nx * px + ny * py) <= arm.l1)
    count_removed(removed, "(19) reachability", ok_n & ~ok_reach)
    return family(contact_law(P.task.friction).name)(P, times, branches, velocities, removed, (x, y, vx, vy, w),
                                                       (px, py, nx, ny, rx, ry, s), ok_reach)
