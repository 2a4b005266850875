"""The hit state as a nonlinear program, built from bat_opt's model functions on CasADi symbols.

Decision variables z = (s, theta1, theta2, theta1_dot, theta2_dot, tau, tau1, tau2, c[, t]):

- s locates the contact: the eccentric anomaly of an ellipse (22)-(23), or for a polygon the
  body-frame angle of the contact normal inside the chosen vertex's normal cone;
- c = k (v_bn - v_on) is the post-impact speed change along n of (10), the unknown of (12);
- t, the hit time, is a variable only in the free-time formulation.

Constraints: (16), (17), (18) with the bat length, n_x >= 0, the task equation (12) with (14)
(c >= 0) and a positive flight time, (25) as g^T qdot = v_bn, the swing constraints (26)-(30)
with tau, tau1, tau2 as variables, and the ranges Theta, Omega as bounds. Cost: E in the chosen
energy model. Every number of the problem is a parameter, so one solver serves every problem of
the same structure (smooth or vertex contact, models, arm) and repeated solves rebuild nothing.
With ``[planner] selection = "robust"`` the cost is E + w J Sigma J^T, the expected squared miss
at the target weighted by w (docs/model.md, sec. 13), with J the exact gradient of the model's own
contact, impact and flight expressions (bat_opt.model.spread) inlined on the symbols.

With Coulomb friction (``task.friction`` > 0, the contact law ``coulomb``) the frictionless task
equation (12) is replaced by the frictional impact of bat_opt.model.friction in one impact mode
per solve (``Structure.mode``, an index into NLP_MODES: sliding throughout, or a slide that
sticks or reverses during compression or restitution, each in either initial slip direction, with
the mode's own inequalities as constraints), so each mode is its own smooth program; the starts
say which modes are tried (formulations._solve). With ``[planner] brake`` the follow-through
constraint (bat_opt.model.braking) is added: the arm can brake to rest inside its joint ranges.
Solved with CasADi's sqpmethod (qpOASES) and Ipopt where it fails, or Ipopt alone (:data:`SOLVERS`).
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from bat_opt.model import arm as A
from bat_opt.model import friction as F
from bat_opt.model import impact as I
from bat_opt.model import swing as S
from bat_opt.model.backend import rotate
from bat_opt.model.arm import Arm
from bat_opt.model.braking import braking_end
from bat_opt.model.flight import flight_state
from bat_opt.model.spread import miss_jacobian
from bat_opt.planners.base import cli_option

from . import _compiled

VARIABLES = ("s", "theta1", "theta2", "theta1_dot", "theta2_dot", "tau", "tau1", "tau2", "c", "t")
#: the uncertainty of the robust cost (docs/model.md, sec. 13): the upper triangles of the object's
#: covariance (6 x 6) and the arm's (4 x 4), the time the object's holds (with cov_prop = 1; 0: at
#: the hit) and the weight w [J/m^2]
UNCERTAINTY = (tuple(f"So{i}{j}" for i in range(6) for j in range(i, 6))
               + tuple(f"Sa{i}{j}" for i in range(4) for j in range(i, 4)) + ("cov_t", "cov_prop", "w_robust"))
PARAMETERS = ("x0", "y0", "vx0", "vy0", "angle0", "omega0", "t_fixed", "dx", "dy", "e", "m_o", "sigma_o",
              "q01", "q02", "tau_p", "g", "shape1", "shape2", "eps1", "eps2", "th2_lo", "th2_hi", "mu") + UNCERTAINTY

#: Ipopt, silent and timed; tight tolerances so that every solution passes bat_opt.verify
IPOPT_OPTIONS = {
    "print_time": False,
    "record_time": True,
    # a trial point outside an impact mode's domain can evaluate to NaN; Ipopt then backtracks,
    # and the failure, if any, is the solve's status rather than a line on stderr
    "show_eval_warnings": False,
    # tol 1e-8 with constraints to 1e-9: the same energies as 1e-10 on 13 random problems, 5 %
    # faster. Ipopt relaxes bounds by 1e-8 (theta1_dot = -0.8500000001 for a limit of 0.85);
    # bound_relax_factor = 0 doubled the worst case's iterations, so solutions are clipped into
    # the bounds instead (formulations._solve.to_plan) and then verified.
    "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8, "constr_viol_tol": 1e-9,
              "acceptable_iter": 0, "max_iter": 200},
}
#: a warm start takes the neighbouring solution as the primal start with a small barrier
#: parameter. Measured one camera frame apart on 49 random problems: Ipopt's dual warm start
#: (warm_start_init_point with pushes of 1e-9, mu_init 1e-6) had the same median (2.3 ms) but a
#: p95 of 10.6 ms against 3.9 ms for this. A warm start that has not converged in 30 iterations
#: is abandoned for the cold multi-start (in the closed loop such solves ran to 200 iterations,
#: 30 ms, when the neighbouring hit state had become infeasible)
WARM_OPTIONS = {"mu_init": 1e-4, "max_iter": 30}
#: the NLP solvers: "sqp" is CasADi's sqpmethod (exact Hessian, qpOASES for the QPs) with Ipopt as
#: its fall-back wherever it fails or ends above its start (formulations._solve); "ipopt" is
#: Ipopt alone, the reference the tests compare against
SOLVERS = ("sqp", "ipopt")
#: the fixed-time NLP's default (formulations.free_time.SOLVER is the free-time one's): on compare
#: --random 300 --seed 11 it gave the statuses of Ipopt alone on every problem and energies within
#: 8.2e-8 J, 2.75 ms CPU median against 4.78 ms (docs/nlp.md, "Solvers"; benchmarks/speed.py checks it)
DEFAULT_SOLVER = "sqp"
#: sqpmethod, silent; failures are statuses (error_on_fail False), never exceptions. Tried on
#: 13 starts of the examples and random problems: qpOASES' defaults solved 9 with Ipopt's optimum
#: and stopped at iteration 1 on the other 4 (the fall-back's case, cheap); convexify_strategy
#: "regularize" solved 6, "eigen-clip" crashed CasADi's stats(), enableRegularisation and sparse
#: changed nothing, enableFlippingBounds/enableRamping off solved none
SQP_OPTIONS = {
    "qpsol": "qpoases", "qpsol_options": {"printLevel": "none", "error_on_fail": False},
    "print_header": False, "print_iteration": False, "print_status": False, "print_time": False,
    "record_time": True, "error_on_fail": False, "max_iter": 50, "tol_pr": 1e-9, "tol_du": 1e-9,
    "show_eval_warnings": False,
}
#: what each solver reports itself as (Plan.solver)
SOLVER_LABELS = {"sqp": "sqpmethod", "ipopt": "Ipopt"}
#: the ``solver`` option on the command line (--solver), declared by the NLP planners
SOLVER_OPTION = cli_option("NLP solver: sqp (CasADi sqpmethod + qpOASES, Ipopt where it fails or ends above its "
                           "start) or ipopt (Ipopt alone, the reference)", SOLVERS)


@dataclass(frozen=True)
class Structure:
    """What a solver is built for; every other number is a parameter."""

    shape: type         # the shape class: its nlp_contact parametrises the contact
    free_time: bool
    impact: str
    energy: str
    arm: Arm
    warm: bool = False
    brake: bool = False     # the follow-through constraint: brake to rest inside Theta
    #: the impact mode with friction, an index into bat_opt.model.friction.NLP_MODES (-1: frictionless)
    mode: int = -1
    #: the cost: E (False), or the robust E + w E[m^2] (docs/model.md, sec. 13)
    robust: bool = False


@dataclass
class Built:
    """A built solver with its constraint bounds and names, and the function that evaluates
    the contact and the energy at a point."""
    solver: ca.Function
    n_x: int
    n_g: int
    lbg: np.ndarray
    ubg: np.ndarray
    g_names: list
    evaluate: ca.Function   # z, p -> contact and derived quantities
    solver_name: str = "ipopt"   # one of SOLVERS


@contextlib.contextmanager
def quiet_stdout():
    """Nothing printed during the block reaches stdout: CasADi's own messages go through
    sys.stdout, C code's printf straight to file descriptor 1; both are silenced (the descriptor
    only where there is one)."""
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            sys.__stdout__.flush()
            saved = os.dup(1)
        except (OSError, ValueError, AttributeError):
            yield
            return
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def _model(st: Structure):
    z = ca.SX.sym("z", len(VARIABLES) if st.free_time else len(VARIABLES) - 1)
    p = ca.SX.sym("p", len(PARAMETERS))
    P = dict(zip(PARAMETERS, ca.vertsplit(p)))
    s, th1, th2, th1d, th2d, tau, tau1, tau2, c = ca.vertsplit(z)[:9]
    t = z[9] if st.free_time else P["t_fixed"]
    x, y, vx, vy, phi, w = flight_state(P["x0"], P["y0"], P["vx0"], P["vy0"], P["angle0"], P["omega0"], P["g"], t)
    # the contact on the object's boundary, (22)-(23)
    gx, gy, nbx, nby = st.shape.nlp_contact(s, P["shape1"], P["shape2"])
    rx, ry = rotate(phi, gx, gy)
    nx, ny = rotate(phi, nbx, nby)
    px, py = x + rx, y + ry
    arm = st.arm
    r16, r17, a = A.ik_residuals(arm, th1, th2, px, py, nx, ny)
    # the task, (10)-(14)
    qx, qy = P["dx"] - x, P["dy"] - y
    tA, tB, tC = I.task_coefficients(qx, qy, nx, ny, vx, vy, P["g"])
    vox, voy = I.contact_point_velocity(vx, vy, w, rx, ry)
    v_on = nx * vox + ny * voy
    nWn = I.nWn_arm(arm, th1, th2, a, nx, ny, P["m_o"], P["sigma_o"], rx, ry, st.impact)
    g1, g2 = A.contact_jacobian_n(arm, th1, th2, a, nx, ny)
    if st.mode >= 0:
        task, v_bn = _frictional_task(st, P, arm, th1, th2, th1d, th2d, c, a, nx, ny, rx, ry, vx, vy, w, qx, qy)
    else:
        v_bn = v_on + c / I.impact_gain(nWn, P["e"], P["m_o"])
        task = [("(12) task equation", tA * c * c + tB * c + tC, 0.0, 0.0),
                ("flight time > 0", qx * (vx + c * nx), 0.0, ca.inf),
                ("(25) g^T qdot = v_bn", g1 * th1d + g2 * th2d - v_bn, 0.0, 0.0)]
    ineq, eq = S.swing_residuals(arm, th1 - P["q01"], th2 - P["q02"], th1d, th2d, tau, tau1, tau2,
                                 S.swing_budget(t, P["tau_p"]), smooth=True, eps=(P["eps1"], P["eps2"]))
    g = [
        ("(16) n.l2 = 0", r16, 0.0, 0.0),
        ("(17) n.(p - J2) = 0", r17, 0.0, 0.0),
        ("(18) l2 <= a <= l2 + lb", a, arm.l2, arm.l2 + arm.lb),
        ("n_x >= 0", nx, 0.0, ca.inf),
    ] + task
    g += [(k, v, -ca.inf, 0.0) for k, v in ineq.items()]
    g += [(k, v, 0.0, 0.0) for k, v in eq.items()]
    if st.brake:
        (e1, e2), _ = braking_end(arm, th1, th2, th1d, th2d, a, nx, ny, c * P["m_o"])
        g += [("follow-through: theta1 stops inside Theta_1", e1, arm.theta1_range[0], arm.theta1_range[1]),
              ("follow-through: theta2 stops above Theta_2", e2 - P["th2_lo"], 0.0, ca.inf),
              ("follow-through: theta2 stops below Theta_2", P["th2_hi"] - e2, 0.0, ca.inf)]
    E = A.energy(arm, th1, th2, th1d, th2d, st.energy, P["g"])
    squared = _squared_miss(st, P, ca.vertcat(x, y, vx, vy, phi, w, th1, th2, th1d, th2d), s, t)
    cost = E + P["w_robust"] * squared if st.robust else E
    extra = ca.vertcat(px, py, nx, ny, v_bn, E, t, rx, ry, squared)
    return z, p, cost, g, extra


def uncertainty_values(object_cov, arm_cov, object_time, weight) -> dict:
    """The :data:`UNCERTAINTY` parameters of a problem's Uncertainty (covariances as arrays)."""
    out = {f"So{i}{j}": float(object_cov[i, j]) for i in range(6) for j in range(i, 6)}
    out.update({f"Sa{i}{j}": float(arm_cov[i, j]) for i in range(4) for j in range(i, 4)})
    out.update(cov_t=0.0 if object_time is None else float(object_time), cov_prop=0.0 if object_time is None else 1.0,
               w_robust=float(weight))
    return out


def _squared_miss(st: Structure, P, xi, s, t):
    """E[m^2] = J Sigma J^T [m^2] at the point: J the exact gradient of the linearised miss
    (bat_opt.model.spread.miss_jacobian, inlined on the symbols), Sigma the object's covariance
    (carried by the drag-free transition from cov_t to t when cov_prop = 1) and the arm's."""
    def sym(prefix, n):
        return ca.vertcat(*[ca.horzcat(*[P[f"{prefix}{min(i, j)}{max(i, j)}"] for j in range(n)]) for i in range(n)])
    numbers = ca.vertcat(P["shape1"], P["shape2"], P["m_o"], P["sigma_o"], P["e"], P["mu"], P["g"], P["dx"], P["dy"])
    J = miss_jacobian(st.shape, st.arm, st.impact, st.mode)(xi, s, numbers)[0]
    dt = P["cov_prop"] * (t - P["cov_t"])
    Jo = J[:6] + ca.vertcat(0.0, 0.0, dt * J[0], dt * J[1], 0.0, dt * J[4])   # Phi^T J: the carried covariance
    Ja = J[6:]
    return ca.mtimes([Jo.T, sym("So", 6), Jo]) + ca.mtimes([Ja.T, sym("Sa", 4), Ja])


def _frictional_task(st: Structure, P, arm, th1, th2, th1d, th2d, c, a, nx, ny, rx, ry, vx, vy, w, qx, qy):
    """The task with Coulomb friction in the structure's impact mode (bat_opt.model.friction): the
    impulse of that mode from the relative contact velocity theta_dot gives, V^+ = V^- + P / m_o
    must pass through the target ((12) with V^+ itself), the mode's guards are >= 0, and
    c = p_n / m_o keeps c the normal speed change. Returns (constraints, v_bn)."""
    mode = F.NLP_MODES[st.mode]
    Vx, Vy, p_n, _, guards, v_bn = F.arm_impact(mode, arm, th1, th2, th1d, th2d, a, nx, ny, rx, ry, vx, vy, w,
                                                P["m_o"], P["sigma_o"], P["mu"], P["e"])
    residual = I.task_coefficients(qx, qy, nx, ny, Vx, Vy, P["g"])[2]   # (12) at c = 0 is V^+'s own condition
    g = [("(12) task equation, with friction", residual, 0.0, 0.0),
         ("flight time > 0", qx * Vx, 0.0, ca.inf),
         ("c = p_n / m_o", c - p_n / P["m_o"], 0.0, 0.0)]
    g += [(f"impact mode {mode.sequence} guard {k}", v, 0.0, ca.inf) for k, v in enumerate(guards)]
    return g, v_bn


def build(st: Structure, solver: str = "ipopt") -> Built:
    """The solver (one of SOLVERS) of the hit-state NLP for ``st``, built once per structure,
    solver and whether compiled functions are asked for (formulations._compiled.enabled)."""
    return _build(st, solver, solver == "sqp" and _compiled.enabled())


build.cache_clear = lambda: _build.cache_clear()   # the cache's interface, as lru_cache has it
build.cache_info = lambda: _build.cache_info()


@lru_cache(maxsize=64)
def _build(st: Structure, solver: str, compiled: bool) -> Built:
    z, p, E, g, extra = _model(st)
    nlp = {"x": z, "p": p, "f": E, "g": ca.vertcat(*[r[1] for r in g])}
    if solver == "ipopt":
        opts = {**IPOPT_OPTIONS, "ipopt": {**IPOPT_OPTIONS["ipopt"], **(WARM_OPTIONS if st.warm else {})}}
        solver_fn = ca.nlpsol("hit_state", "ipopt", nlp, opts)
    elif solver == "sqp":
        def make(source=None):
            with quiet_stdout():   # qpOASES prints its copyright banner from C, whatever printLevel says
                return ca.nlpsol("hit_state_sqp", "sqpmethod", nlp if source is None else source, SQP_OPTIONS)
        lib = None
        if compiled:   # the same functions, compiled (formulations._compiled)
            lib = _compiled.library("hit_state_sqp", _compiled.key(st, solver, SQP_OPTIONS), make)
        solver_fn = make(str(lib)) if lib else make()
    else:
        raise ValueError(f"solver {solver!r}: expected one of {', '.join(SOLVERS)}")
    evaluate = ca.Function("evaluate", [z, p], [extra, ca.vertcat(*[r[1] for r in g])])
    return Built(solver_fn, z.shape[0], len(g), np.array([r[2] for r in g], dtype=float),
                 np.array([r[3] for r in g], dtype=float), [r[0] for r in g], evaluate, solver)
