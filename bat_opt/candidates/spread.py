"""The expected squared miss E[m^2] at the target of candidate hit states (docs/model.md, sec. 13):
the exact gradient of the linearised miss (bat_opt.model.spread) against the problem's
uncertainty, on numpy batches."""

from __future__ import annotations

import numpy as np

from bat_opt.candidates.states import States
from bat_opt.problem import Problem


def miss_numbers(problem: Problem, shape_params) -> list:
    """The numbers bat_opt.model.spread.miss_jacobian takes besides xi and s (its NUMBERS), for
    the contact parametrisation ``shape_params`` of the shape's nlp_choice."""
    P = problem
    return [shape_params[0], shape_params[1], P.object.mass, P.object.inertia, P.task.restitution, P.task.friction,
            P.model.gravity, *P.task.target]


def squared_miss(problem: Problem, t_hit, xi, s, shape_params, mode):
    """E[m^2] = J Sigma J^T [m^2] of hits at times t_hit [s] (N,) with uncertain states xi (N, 10)
    (object at the hit, then theta, theta_dot), NLP contact parameters s (N,), their
    shape_params (N, 2) and friction modes (N,) (-1: frictionless), under the problem's
    Uncertainty (the object's covariance carried to each hit time). Exact J
    (bat_opt.model.spread.miss_gradient); NaN where the linearisation is singular."""
    from bat_opt.model.spread import miss_gradient

    P = problem
    t_hit = np.atleast_1d(np.asarray(t_hit, dtype=float))
    if len(t_hit) == 0:
        return np.empty(0)
    numbers = np.array([miss_numbers(P, sp) for sp in shape_params], dtype=float)
    J = miss_gradient(type(P.object.shape), P.arm, P.model.impact, mode, xi, s, numbers)
    So = P.uncertainty.object_cov_at(t_hit)
    Sa = np.array(P.uncertainty.arm_cov)
    Jo, Ja = J[:, :6], J[:, 6:]
    return np.einsum("ni,nij,nj->n", Jo, So, Jo) + np.einsum("ni,ij,nj->n", Ja, Sa, Ja)


def state_squared_miss(problem: Problem, st: States, idx, theta1_dot=None) -> np.ndarray:
    """E[m^2] [m^2] of the states ``idx`` (integer indices, at their feasible theta1_dot, or at
    ``theta1_dot`` [rad/s] of the same length on each state's line (25)), see :func:`squared_miss`."""
    P = problem
    idx = np.atleast_1d(np.asarray(idx, dtype=int))
    if len(idx) == 0:
        return np.empty(0)
    t = st.times[st.ti[idx]]
    flight = np.column_stack([np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in P.flight.at(t)])
    th1d = st.theta1_dot[idx] if theta1_dot is None else np.asarray(theta1_dot, dtype=float)
    xi = np.column_stack([flight, st.theta1[idx], st.theta2[idx], th1d, st.lam1[idx] + st.lam2[idx] * th1d])
    shape = P.object.shape
    u, inv = np.unique(st.s[idx], return_inverse=True)
    choices = [shape.nlp_choice(float(v)) for v in u]
    s0 = np.array([c[2] for c in choices])[inv]
    params = [choices[k][0] for k in inv]
    return squared_miss(P, t, xi, s0, params, st.mode[idx])
