"""The swing: joint velocities and timings that reach a hit state (Sec. III-D, (25)-(31)).

Each joint k accelerates at a constant rate for tau_k, then cruises at theta_k_dot until the hit,
tau after the swing starts. Joint angles here are *displacements from the start pose*,
dtheta_k = theta_k - theta_k(0) (docs/model.md, secs. 2 and 6). With r_k = dtheta_k / theta_k_dot, (27) gives
tau = r_k + tau_k / 2, and the constraints (26), tau > tau_k, (29) and (30) become (31) on tau1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from bat_opt.registry import Registry
from bat_opt.model.backend import _NP as _NP_OPS, cubic_root_triple, ops
from bat_opt.model.arm import Arm, contact_jacobian_n


@dataclass(frozen=True)
class SwingModel:
    """How (29) bounds each joint's acceleration time: ``eps(arm)`` is the (eps_1, eps_2) [s]
    added to tau_k >= |theta_k_dot| / delta_k (:func:`timing_bounds`)."""

    name: str
    eps: Callable[[Arm], tuple]
    summary: str = ""    #: one line for the docs


#: name -> SwingModel, in registration order (the problem's ``[model] swing``, ``--swing-model``)
SWING_MODELS: Registry = Registry("swing model")


def register_swing_model(model: SwingModel) -> SwingModel:
    """Make ``model`` available under ``model.name`` (``[model] swing``)."""
    return SWING_MODELS.register(model.name, model)


register_swing_model(SwingModel("paper", lambda arm: (0.0, 0.0),
                                "(29) as printed: the acceleration steps, unbounded jerk"))
register_swing_model(SwingModel(
    "jerk-limited", lambda arm: tuple(d / j for d, j in zip(arm.phi, arm.jerk)),
    "(29) with the jerk ramps, tau_k >= |theta_k_dot| / delta_k + delta_k / j_k, so that a jerk-limited "
    "(Ruckig) swing always fits the plan's time budget"))


def swing_budget(t_hit, tau_p):
    """tau_max - tau_p: the longest swing (30) allows for a hit at t_hit when planning takes
    tau_p [s] (numpy or CasADi: the free-time NLP's hit time is a variable)."""
    return t_hit - tau_p


def lambdas(arm: Arm, theta1, theta2, a, nx, ny, v_bn):
    """(lam1 [rad/s], lam2 [-]) of Sec. III-E with theta2_dot = lam1 + lam2 theta1_dot, from
    (24)-(25), for the pose theta1, theta2 [rad], the contact at distance a [m] from J2 with unit
    normal (nx, ny), and the normal batting velocity v_bn [m/s].

    v_bn = g1 theta1_dot + g2 theta2_dot with g = J^T n, so lam1 = v_bn / g2 and lam2 = -g1 / g2:
    the printed lam1 = v_bn / (a n^T l2_perp), lam2 = -1 - l1 n^T l1_perp / (a n^T l2_perp),
    valid whichever face of the bat touches (n = -l2_perp in the text, n = +l2_perp in the
    mirrored poses of Fig. 5).
    """
    g1, g2 = contact_jacobian_n(arm, theta1, theta2, a, nx, ny)
    return v_bn / g2, -g1 / g2


def timing_terms(dtheta1, dtheta2, theta1_dot, theta2_dot, delta1, delta2, budget, eps=(0.0, 0.0)):
    """The terms of (31) [s]: ((two of its max), (three of its min)); the arguments as in
    :func:`timing_bounds`."""
    o = ops(dtheta1, dtheta2, theta1_dot, theta2_dot)
    r1 = dtheta1 / theta1_dot
    r2 = dtheta2 / theta2_dot
    return ((o.fabs(theta1_dot) / delta1 + eps[0], o.fabs(theta2_dot) / delta2 + eps[1] - 2.0 * (r1 - r2)),
            (2.0 * r1, 4.0 * r2 - 2.0 * r1, 2.0 * (budget - r1)))


def timing_bounds(dtheta1, dtheta2, theta1_dot, theta2_dot, delta1, delta2, budget, eps=(0.0, 0.0)):
    """Left and right sides of (31) [s]; a feasible tau1 exists iff lhs <= rhs.

    dtheta_k are the displacements from the start pose [rad], theta_k_dot the hit rates [rad/s],
    delta_k the acceleration limits [rad/s^2]. ``budget`` is tau_max - tau_p, the longest swing (30) allows. ``eps`` = (delta_k / j_k) adds
    the jerk ramps of a jerk-limited swing to (29): tau_k >= |theta_k_dot| / delta_k + eps_k
    (a trapezoidal acceleration with ramps of delta_k / j_k reaches theta_k_dot in that time and,
    being symmetric, covers theta_k_dot tau_k / 2 as the paper's step does, so (27) still holds).
    eps = 0 is the paper's (29).
    """
    o = ops(dtheta1, dtheta2, theta1_dot, theta2_dot)
    (L1, L2), (R1, R2, R3) = timing_terms(dtheta1, dtheta2, theta1_dot, theta2_dot, delta1, delta2, budget, eps)
    return o.fmax(L1, L2), o.fmin(o.fmin(R1, R2), R3)


def timing(dtheta1, dtheta2, theta1_dot, theta2_dot, delta1, delta2, budget, eps=(0.0, 0.0)):
    """(tau, tau1, tau2) [s]: tau1 at the midpoint of (31) (Sec. III-D), tau and tau2 from (27);
    the arguments as in :func:`timing_bounds`."""
    lhs, rhs = timing_bounds(dtheta1, dtheta2, theta1_dot, theta2_dot, delta1, delta2, budget, eps)
    tau1 = 0.5 * (lhs + rhs)
    tau = dtheta1 / theta1_dot + 0.5 * tau1
    tau2 = 2.0 * (tau - dtheta2 / theta2_dot)
    return tau, tau1, tau2


def swing_residuals(arm: Arm, dtheta1, dtheta2, theta1_dot, theta2_dot, tau, tau1, tau2, budget,
                    smooth: bool = False, eps=(0.0, 0.0)):
    """Every swing constraint with tau, tau1, tau2 [s] as free values (for checks and NLPs), for
    the displacements dtheta_k [rad] and hit rates theta_k_dot [rad/s] and the budget
    tau_max - tau_p [s].

    Returns (inequalities, equalities): dicts of residuals, satisfied when every inequality is
    <= 0 and every equality is 0. Strict inequalities of the paper are written non-strict.
    ``smooth`` (for NLPs) writes each |v| <= bound of (29) as the two linear inequalities
    +-v <= bound and leaves tau_k >= 0 and Omega to the variable bounds. ``eps``: see
    :func:`timing_bounds` (29 becomes tau_k delta_k >= |theta_k_dot| + eps_k delta_k).
    """
    o = ops(dtheta1, dtheta2, theta1_dot, theta2_dot, tau, tau1, tau2)
    (w1, w2), (d1, d2) = arm.omega, arm.phi
    ineq = {
        "(26) theta1_dot dtheta1 > 0": -theta1_dot * dtheta1,
        "(26) theta2_dot dtheta2 > 0": -theta2_dot * dtheta2,
        "tau > tau1": tau1 - tau,
        "tau > tau2": tau2 - tau,
        "(30) tau <= tau_max - tau_p": tau - budget,
    }
    if smooth:
        ineq.update({
            "(29) tau1 delta1 >= theta1_dot": theta1_dot + eps[0] * d1 - tau1 * d1,
            "(29) tau1 delta1 >= -theta1_dot": -theta1_dot + eps[0] * d1 - tau1 * d1,
            "(29) tau2 delta2 >= theta2_dot": theta2_dot + eps[1] * d2 - tau2 * d2,
            "(29) tau2 delta2 >= -theta2_dot": -theta2_dot + eps[1] * d2 - tau2 * d2,
        })
    else:
        ineq.update({
            "tau1 > 0": -tau1,
            "tau2 > 0": -tau2,
            "(29) tau1 delta1 >= |theta1_dot|": o.fabs(theta1_dot) + eps[0] * d1 - tau1 * d1,
            "(29) tau2 delta2 >= |theta2_dot|": o.fabs(theta2_dot) + eps[1] * d2 - tau2 * d2,
            "Omega_1": o.fabs(theta1_dot) - w1,
            "Omega_2": o.fabs(theta2_dot) - w2,
        })
    eq = {
        "(27) k=1": theta1_dot * (tau - 0.5 * tau1) - dtheta1,
        "(27) k=2": theta2_dot * (tau - 0.5 * tau2) - dtheta2,
    }
    return ineq, eq


def _abs_interval(D, delta, limit, T, eps):
    """The interval of |v| allowed for one joint by its own inequalities, closed form.

    (29) with tau_k <= 2 r_k gives v^2 / delta + eps |v| <= 2 D; (29) with tau <= T gives
    v^2 / delta - (2 T - eps) |v| + 2 D <= 0, i.e. |v| between delta (T' -+ sqrt(T'^2 - 2 D / delta))
    with T' = T - eps / 2 (the lower root written without cancellation); Omega gives |v| <= limit.
    """
    o = ops(D, delta, limit, T, eps)
    Tp = T - 0.5 * eps
    disc = Tp * Tp - 2.0 * D / delta
    sq = o.sqrt(o.where(disc >= 0, disc, o.nan))
    lo = 2.0 * D / (Tp + sq)
    cap = 4.0 * D / (eps + o.sqrt(eps * eps + 8.0 * D / delta))   # root of v^2/delta + eps v = 2 D
    hi = o.fmin(o.fmin(limit, cap), delta * (Tp + sq))
    return lo, hi  # NaN (and so empty) when T'^2 < 2 D / delta


def _sorted(values, o):
    """``values`` sorted ascending (a list; NaN-free): numpy sorts stacked, CasADi by insertion
    with fmin and fmax, which give the same values."""
    if o is not _NP_OPS:
        out = []
        for v in values:    # insertion: carry the larger value down the sorted list
            for j in range(len(out)):
                out[j], v = o.fmin(out[j], v), o.fmax(out[j], v)
            out.append(v)
        return out
    return list(np.moveaxis(np.sort(np.stack(values, axis=-1), axis=-1), -1, 0))


def velocity_pieces(arm: Arm, dtheta1, dtheta2, lam1, lam2, budget, eps=(0.0, 0.0)):
    """:func:`velocity_set` on components (numpy, elementwise, or CasADi): lists of the seven
    pieces' (lo, hi, feasible), between the interval's two ends and the two cubics' roots."""
    o = ops(dtheta1, dtheta2, lam1, lam2, budget, *arm.phi, *arm.omega, *eps)
    d1, d2 = arm.phi
    w1, w2 = arm.omega
    T = budget
    s1, s2 = o.sign(dtheta1), o.sign(dtheta2)
    D1, D2 = o.fabs(dtheta1), o.fabs(dtheta2)
    l1, l2 = lam1, lam2
    nan = o.nan
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ax, bx = _abs_interval(D1, d1, w1, T, eps[0])
        ay, by = _abs_interval(D2, d2, w2, T, eps[1])
        # theta1_dot = s1 |x|; theta2_dot = s2 |y| = lam1 + lam2 theta1_dot
        x_lo, x_hi = o.where(s1 > 0, ax, -bx), o.where(s1 > 0, bx, -ax)
        y_lo, y_hi = o.where(s2 > 0, ay, -by), o.where(s2 > 0, by, -ay)
        u, v = (y_lo - l1) / l2, (y_hi - l1) / l2
        flat = l2 == 0
        inside = o.land(y_lo <= l1, l1 <= y_hi)
        lo0 = o.where(flat, o.where(inside, x_lo, nan), o.fmax(x_lo, o.fmin(u, v)))
        hi0 = o.where(flat, o.where(inside, x_hi, nan), o.fmin(x_hi, o.fmax(u, v)))
        empty = o.lnot(lo0 <= hi0)
        lo0, hi0 = o.where(empty, 0.0, lo0), o.where(empty, 0.0, hi0)
        e1, e2 = eps
        cubics = (cubic_root_triple(s2 * l2 / d1, s2 * l1 / d1 + e1 * s1 * s2 * l2,
                                    2.0 * D1 * s2 * l2 - 4.0 * D2 * s1 + e1 * s1 * s2 * l1, 2.0 * D1 * s2 * l1)
                  + cubic_root_triple(s1 * l2 * l2 / d2, 2.0 * s1 * l1 * l2 / d2 + e2 * s1 * s2 * l2,
                                      s1 * l1 * l1 / d2 + 2.0 * D2 * s1 - 4.0 * D1 * s2 * l2 + e2 * s1 * s2 * l1,
                                      -4.0 * D1 * s2 * l1))
        pts = [lo0, hi0] + [o.where(o.isfinite(r), o.fmin(o.fmax(r, lo0), hi0), lo0) for r in cubics]
        pts = _sorted(pts, o)
        los, his, oks = pts[:-1], pts[1:], []
        for lo, hi in zip(los, his):
            x = 0.5 * (lo + hi)
            y = lam1 + lam2 * x
            lhs, rhs = timing_bounds(dtheta1, dtheta2, x, y, d1, d2, T, eps)
            ok = o.land(o.land(o.land(x * dtheta1 > 0, y * dtheta2 > 0), o.land(o.fabs(x) <= w1, o.fabs(y) <= w2)),
                        o.land(o.land(lhs <= rhs, hi > lo), o.lnot(empty)))
            oks.append(ok)
    return los, his, oks


def velocity_set(arm: Arm, dtheta1, dtheta2, lam1, lam2, budget, eps=(0.0, 0.0)):
    """The exact set of theta1_dot [rad/s] admitted by (26), (31), Omega_1 and Omega_2 (numpy),
    for the displacements dtheta_k [rad], (lam1, lam2) of :func:`lambdas` and the budget [s].

    With theta2_dot = lam1 + lam2 theta1_dot, the signs of both velocities are fixed by (26).
    Six of the inequalities of (31) with Omega involve one joint only and bound |theta_k_dot| to
    an interval in closed form (:func:`_abs_interval`); mapped through the affine theta2_dot
    they leave one interval of theta1_dot. The two cross terms of (31),
    |theta1_dot| / delta1 <= 4 r2 - 2 r1 and |theta2_dot| / delta2 + 2 r2 <= 4 r1, are cubics in
    theta1_dot once multiplied by |theta1_dot theta2_dot| > 0 (footnote 4); their real roots
    split the interval into pieces on which every inequality keeps its truth value, and each
    piece is tested once at its midpoint. Returns (lo, hi, feasible) of shape (..., 7)
    (:func:`velocity_pieces` on components).
    """
    dtheta1, dtheta2, lam1, lam2 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (dtheta1, dtheta2, lam1, lam2)))
    T = np.broadcast_to(np.asarray(budget, dtype=float), lam1.shape)
    return tuple(np.stack(part, axis=-1) for part in velocity_pieces(arm, dtheta1, dtheta2, lam1, lam2, T, eps))


def closest_piece(los, his, oks, target):
    """:func:`closest_feasible` on the lists of pieces of :func:`velocity_pieces` (numpy,
    elementwise, or CasADi): (best, eta_a, eta_b)."""
    o = ops(target, *los, *his)
    xs, keys = [], []
    for lo, hi, ok in zip(los, his, oks):
        x = o.fmin(o.fmax(target, lo), hi)
        dist = o.where(ok, o.fabs(x - target), o.inf)
        xs.append(x)
        keys.append(o.where(o.isnan(dist), -o.inf, dist))   # argmin's order: a NaN is least
    j, xj, kj = 0.0, xs[0], keys[0]
    for k in range(1, len(xs)):     # the first piece of least distance
        better = keys[k] < kj
        j, xj, kj = o.where(better, float(k), j), o.where(better, xs[k], xj), o.where(better, keys[k], kj)
    best = o.where(o.isfinite(kj), xj, o.nan)
    # grow the chosen piece over adjacent feasible pieces (zero-length pieces at repeated
    # breakpoints do not interrupt a run)
    okz = [o.lor(ok, hi <= lo) for lo, hi, ok in zip(los, his, oks)]
    run = [0.0]
    for k in range(1, len(okz)):
        run.append(run[-1] + o.where(o.land(okz[k], okz[k - 1]), 0.0, 1.0))
    run_j = run[0]
    for k in range(1, len(run)):
        run_j = o.where(j == k, run[k], run_j)
    lo_min, hi_max = o.inf, -o.inf
    for k in range(len(run)):
        same = o.land(run[k] == run_j, oks[k])
        lo_min = o.fmin(lo_min, o.where(same, los[k], o.inf))
        hi_max = o.fmax(hi_max, o.where(same, his[k], -o.inf))
    missing = o.isnan(best)
    return best, o.where(missing, o.nan, lo_min), o.where(missing, o.nan, hi_max)


def closest_feasible(lo, hi, ok, target):
    """The feasible theta1_dot [rad/s] nearest ``target`` (for a convex E: the minimiser when
    target = eta_c) and the bounds [eta_a, eta_b] of the feasible piece that holds it, from the
    pieces (lo, hi, ok) of :func:`velocity_set` (numpy; :func:`closest_piece` on components).

    Adjacent feasible pieces are one interval; NaN where nothing is feasible.
    """
    target = np.broadcast_to(np.asarray(target, dtype=float), lo.shape[:-1])
    split = lambda arr: list(np.moveaxis(arr, -1, 0))
    return closest_piece(split(lo), split(hi), split(ok), target)
