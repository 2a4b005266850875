"""Physics is proven, not asserted: re-simulate a plan and check every constraint.

The re-simulation follows the paper's chain for the arm state alone: the bat line and its
contact with the object's support point (Sec. III-A, (16)-(18)), the batting velocity (24), the
impulse with the problem's W and contact law, the velocity jump (1)-(2), and the free flight (11)
to the target. The checks are (14), (18), the ranges Theta_1, Theta_2 and the swing constraints
(26)-(31).

:func:`resimulate` starts from the arm state alone (theta, theta_dot at t_hit), finds where the
bat touches the object from the geometry, applies the impact and flies the object freely to its
closest approach to the target. Its W and impulse are its own: :data:`REFERENCE_W` builds each
impact model's W from matrices (the exact rigid J M^-1 J^T of docs/model.md, sec. 5, or the
printed W of Sec. III-C), and :data:`REFERENCE_LAWS` gives each contact law's impulse (the
paper's (8) along n without friction; with Coulomb friction, docs/model.md, sec. 12, the
impact integrated in the normal impulse, with its mode). A registered model or law without a
reference here is an error, never a silent default. :func:`check_plan` evaluates every range
and swing constraint with the model's own functions (the same ones the NLPs use), and
:func:`verify_plan` writes both into a plan, demoting it to CHECK_FAILED if a check fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from bat_opt.registry import Registry
from bat_opt.model.arm import contact_jacobian_n, link_dirs, point_velocity
from bat_opt.model.backend import cross
from bat_opt.model.friction import MODES, NLP_MODES, frictional_impact, mode_of
from bat_opt.model.constants import CONSTRAINT_TOL, CONTACT_TOL, SAME_CONTACT_TOL, TARGET_TOL
from bat_opt.model.flight import closest_approach
from bat_opt.model.impact import contact_point_velocity, impulse, object_after
from bat_opt.model.impact_models import contact_law
from bat_opt.plan import Plan, Status
from bat_opt.model.swing import swing_residuals


@dataclass(frozen=True)
class Resimulation:
    """What :func:`resimulate` found at the hit, in SI units."""

    contact_point: tuple[float, float]    #: p, the object's boundary point nearest the bat line [m]
    contact_normal: tuple[float, float]   #: n, the bat line's unit normal towards the object
    a: float                      #: distance of the contact from J2 along the bat [m]
    gap: float                    #: signed distance of the object's boundary from the bat line [m]
    v_n: float                    #: pre-impact normal contact velocity (< 0: approaching) [m/s]
    impulse: float                #: I_r [N s]
    velocity_after: tuple[float, float]   #: V_o^+ [m/s]
    angular_velocity_after: float         #: omega_o^+ [rad/s]
    flight_time: float            #: hit to closest approach [s]
    target_error: float           #: closest approach of the centre to the target [m]
    impulse_t: float = 0.0        #: tangential impulse along t = n_perp (friction) [N s]
    mode: str = "frictionless"    #: the impact's mode sequence (bat_opt.model.friction.MODES)
    nlp_mode: int = -1            #: its case, an index into bat_opt.model.friction.NLP_MODES (-1: none)


def _perp(v):
    return np.array([-v[1], v[0]])


def _rigid_reference_W(arm, th1, th2, a, W_o):
    """W_o + J M^-1 J^T [1/kg] (2x2, world axes), W_o the object's part, with M assembled from the bodies (link 1 about J1;
    link 2 and the bat about their centres, sigma - m d^2) and J the Jacobian of the bat point at a."""
    l1h = np.array([math.cos(th1), math.sin(th1)])
    l2h = np.array([math.cos(th1 + th2), math.sin(th1 + th2)])
    J = np.column_stack([arm.l1 * _perp(l1h) + a * _perp(l2h), a * _perp(l2h)])
    M = np.diag([arm.sigma1, 0.0])
    for m, d, s in ((arm.m2, arm.d2, arm.sigma2), (arm.mb, arm.db, arm.sigmab)):
        Jc = np.column_stack([arm.l1 * _perp(l1h) + d * _perp(l2h), d * _perp(l2h)])
        M = M + m * Jc.T @ Jc + (s - m * d * d) * np.ones((2, 2))
    return W_o + J @ np.linalg.solve(M, J.T)


def _paper_reference_W(arm, th1, th2, a, W_o):
    """The printed W of Sec. III-C, as a matrix [1/kg] (2x2, world axes), W_o the object's part."""
    l1h = np.array([math.cos(th1), math.sin(th1)])
    l2h = np.array([math.cos(th1 + th2), math.sin(th1 + th2)])
    s2bar = arm.sigma2 + arm.m2 * arm.l1**2
    sbbar = arm.sigmab + arm.mb * float(np.sum((arm.l1 * l1h + arm.db * l2h) ** 2))
    return (W_o + arm.l1 / arm.sigma1 * np.outer(_perp(l1h), arm.l1 * _perp(l1h) + a * _perp(l2h))
            + a * a / (s2bar + sbbar) * np.outer(_perp(l2h), _perp(l2h)))


#: the re-simulation's own W of each impact model (bat_opt.model.impact_models), written from
#: matrices rather than from the planner's expressions: a registered impact model without a
#: reference here cannot be re-simulated (an error, never the paper's W by default)
REFERENCE_W = Registry("impact model", "the re-simulation has no reference W for it (it has {known})")
REFERENCE_W.register("rigid", _rigid_reference_W)
REFERENCE_W.register("paper", _paper_reference_W)


def _effective_W(arm, th1, th2, a, m_o, sigma_o, rx, ry, model):
    """W [1/kg], 2x2 in world axes, built from matrices, independently of bat_opt.model.impact.nWn_arm,
    bat_opt.model.friction.arm_inverse_mass and arm.mass_matrix: the object's I/m_o + r_perp
    r_perp^T / sigma_o with the bat's part of :data:`REFERENCE_W` for ``model`` (rigid: J M^-1 J^T;
    paper: the printed W of Sec. III-C). An unknown model is an InvalidArgument.
    """
    bat = REFERENCE_W.lookup(model)
    r = np.array([rx, ry])
    return bat(arm, th1, th2, a, np.eye(2) / m_o + np.outer(_perp(r), _perp(r)) / sigma_o)


def _frictionless_reference(W, n, t, v_n, v_t, mu, e):
    """The paper's impulse (8) along n: (I_n [N s], I_t = 0, mode name, NLP mode -1)."""
    return (impulse(v_n, float(n @ W @ n), e) if v_n < 0 else 0.0), 0.0, "frictionless", -1


def _coulomb_reference(W, n, t, v_n, v_t, mu, e):
    """Coulomb friction (docs/model.md, sec. 12): (I_n, I_t [N s], mode name, NLP mode)."""
    I, I_t, code, nlp_mode = 0.0, 0.0, None, -1
    if v_n < 0:
        imp = frictional_impact(v_n, v_t, n @ W @ n, n @ W @ t, t @ W @ t, mu, e)
        I, I_t, code = float(imp.p_n), float(imp.p_t), int(imp.mode)
        if code != 1:   # the NLP mode it takes (stick from rest has none)
            nlp_mode = NLP_MODES.index(mode_of(imp))
    return I, I_t, (MODES[code] if code is not None else "none"), nlp_mode


#: the re-simulation's impulse of each contact law (bat_opt.model.impact_models.CONTACT_LAWS)
REFERENCE_LAWS = Registry("contact law", "the re-simulation has no reference impulse for it (it has {known})")
REFERENCE_LAWS.register("frictionless", _frictionless_reference)
REFERENCE_LAWS.register("coulomb", _coulomb_reference)


def resimulate(problem, t_hit, theta, theta_dot) -> Resimulation:
    """The hit of the arm state (theta, theta_dot) at t_hit, from the geometry alone.

    Parameters
    ----------
    problem : bat_opt.problem.Problem
        Its flight gives the object's state at t_hit; its object, restitution e, impact model,
        target and gravity are used.
    t_hit : float
        Hit time [s] (planning time).
    theta, theta_dot : pair of float
        Joint angles [rad] and rates [rad/s] of the arm at the hit.

    Returns
    -------
    Resimulation
        The contact is the object's support point along the bat line's normal towards the
        object (n, so that the bat pushes along +n); the impulse is (8) with the problem's W when
        the contact approaches (v_n < 0), else 0; the object then flies drag-free to its closest
        approach to the target.
    """
    P, arm = problem, problem.arm
    x, y, Vx, Vy, phi, w = (float(v) for v in P.flight.at(t_hit))
    th1, th2 = theta
    (c1, s1), (c12, s12) = link_dirs(th1, th2)
    j2x, j2y = arm.l1 * c1, arm.l1 * s1
    # the bat line's normal that points to the object's side is the contact's inward normal
    side = np.sign(-s12 * (x - j2x) + c12 * (y - j2y))
    nx, ny = -s12 * side, c12 * side
    rx, ry = (float(v) for v in P.object.shape.support(phi, nx, ny))
    px, py = x + rx, y + ry
    gap = nx * (px - j2x) + ny * (py - j2y)  # 0 when the boundary just touches the bat line
    a = c12 * (px - j2x) + s12 * (py - j2y)
    g1, g2 = contact_jacobian_n(arm, th1, th2, a, nx, ny)
    v_bn = g1 * theta_dot[0] + g2 * theta_dot[1]
    vox, voy = contact_point_velocity(Vx, Vy, w, rx, ry)
    v_n = nx * vox + ny * voy - v_bn
    W = _effective_W(arm, th1, th2, a, P.object.mass, P.object.inertia, rx, ry, P.model.impact)
    n, t = np.array([nx, ny]), np.array([-ny, nx])
    mu, e = P.task.friction, P.task.restitution
    law = contact_law(mu)
    reference = REFERENCE_LAWS.lookup(law.name)
    v_bt = float(t @ np.array(point_velocity(arm, th1, th2, *theta_dot, a)))
    v_t = float(t @ np.array([vox, voy])) - v_bt
    I, I_t, mode, nlp_mode = reference(W, n, t, v_n, v_t, mu, e)
    if not law.frictional:      # along n alone, (1)
        Vx2, Vy2, w2 = object_after(Vx, Vy, w, rx, ry, nx, ny, I, P.object.mass, P.object.inertia)
    else:
        Px, Py = I * nx + I_t * t[0], I * ny + I_t * t[1]
        Vx2, Vy2 = Vx + Px / P.object.mass, Vy + Py / P.object.mass
        w2 = w + cross(rx, ry, Px, Py) / P.object.inertia
    tf, err = closest_approach(x, y, Vx2, Vy2, *P.task.target, P.model.gravity)
    return Resimulation((px, py), (nx, ny), a, gap, v_n, I, (Vx2, Vy2), w2, tf, err, I_t, mode, nlp_mode)


def check_plan(problem, plan: Plan, sim: Resimulation | None = None) -> dict:
    """Every constraint of a hit state: name -> violation (>= 0, in the constraint's own unit:
    rad, rad/s, s or m).

    Swing and range constraints are 0 when satisfied; "contact gap", "same contact" and
    "target error" are distances [m] that :func:`verify_plan` holds to their tolerances, "same
    normal" the distance between the plan's and the pose's unit normals [-]. ``sim`` is the
    plan's :func:`resimulate` result (computed if None)."""
    P, arm = problem, problem.arm
    th1, th2 = plan.theta
    th1d, th2d = plan.theta_dot
    q0 = P.task.initial_pose
    sim = sim or resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    out = {}
    ineq, eq = swing_residuals(arm, th1 - q0[0], th2 - q0[1], th1d, th2d, plan.tau, plan.tau1, plan.tau2,
                               P.swing_budget(plan.t_hit), eps=P.swing_eps)
    out.update({k: max(0.0, float(v)) for k, v in ineq.items()})
    out.update({k: abs(float(v)) for k, v in eq.items()})
    (a1, b1), (a2, b2) = arm.theta1_range, P.theta2_limits
    out["Theta_1"] = max(0.0, a1 - th1, th1 - b1)
    out["Theta_2"] = max(0.0, a2 - th2, th2 - b2)
    out["(18) contact on the bat"] = max(0.0, arm.l2 - sim.a, sim.a - (arm.l2 + arm.lb))
    out["contact gap"] = abs(sim.gap)
    # the contact the pose makes is the one the plan reports
    out["same contact"] = math.hypot(sim.contact_point[0] - plan.contact_point[0],
                                     sim.contact_point[1] - plan.contact_point[1])
    # and the bat's normal there is the plan's (n = +-l2_perp of the pose: a unit vector, so the
    # distance is the angle between them for small angles [rad])
    out["same normal"] = math.hypot(sim.contact_normal[0] - plan.contact_normal[0],
                                    sim.contact_normal[1] - plan.contact_normal[1])
    out["(14) approaching contact"] = max(0.0, sim.v_n)
    out["target error"] = sim.target_error
    return out


#: the tolerance each check of :func:`check_plan` is held to
def _tolerance(name: str) -> float:
    if name == "target error":
        return TARGET_TOL
    if name == "contact gap":
        return CONTACT_TOL
    if name == "same contact":
        return SAME_CONTACT_TOL
    return CONSTRAINT_TOL


def verify_plan(problem, plan: Plan) -> Plan:
    """Re-simulate ``plan``: a new plan with what the simulation says (post-impact velocity,
    flight time, target error), demoted to CHECK_FAILED with its violations if a check fails.
    A plan that is not ok comes back unchanged."""
    if not plan.ok:
        return plan
    if not all(math.isfinite(v) for v in (*plan.theta, *plan.theta_dot, plan.tau, plan.tau1, plan.tau2, plan.t_hit,
                                          *plan.contact_point, *plan.contact_normal)):
        return replace(plan, status=Status.CHECK_FAILED, reason="the plan has non-finite values")
    sim = resimulate(problem, plan.t_hit, plan.theta, plan.theta_dot)
    plan = plan.replaced(object_velocity_after=tuple(float(v) for v in sim.velocity_after),
                         object_angular_velocity_after=float(sim.angular_velocity_after),
                         target_error=float(sim.target_error), flight_time=float(sim.flight_time),
                         impact_mode=sim.mode)
    checks = check_plan(problem, plan, sim)
    failed = {k: v for k, v in checks.items() if not v <= _tolerance(k)}
    if failed:
        plan = plan.replaced(status=Status.CHECK_FAILED, violations=failed,
                             reason="failed checks: " + ", ".join(f"{k} by {v:.3g}" for k, v in failed.items()))
    return plan
