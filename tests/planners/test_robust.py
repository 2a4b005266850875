"""Robust hit selection (issue 12; docs/model.md, sec. 13): the linearised miss at the target,
its exact derivatives, and both planners choosing by it. References share no code with
bat_opt.model.spread: finite differences and Monte Carlo of bat_opt.verify's independent
re-simulation (its W from matrices, its support-point contact), with the contact time found by
a root search of the re-simulated gap."""

import math
import re

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from bat_opt.candidates import squared_miss
from bat_opt.model.flight import FreeFlight
from bat_opt.planners import get_planner
from bat_opt.problem import ARM_STD, OBJECT_STD, ProblemError, default_problem, load_problem, problem_from_dict, \
    problem_data
from bat_opt.verify import resimulate
from formulations._nlp import Structure, _model
from formulations._solve import structure
from conftest import ARM, EXAMPLES

EXAMPLE_FILES = ["fig5_6_ellipse.toml", "fig7_polygon.toml", "fig8a_pingpong.toml", "fig8b_hexagon.toml",
                 "capsule.toml"]


def example(name):
    return load_problem(EXAMPLES / name)


def solve(problem, planner, selection, **options):
    P = problem.with_settings(selection=selection)
    pl = get_planner(planner)
    return pl.solve(P, pl.Options(**options) if options else None)


# --- the independent reference: re-simulate a perturbed hit --------------------------------------

def hit_of(problem, t, xi):
    """The re-simulated hit of the object in state xi[:6] at t (flying drag-free) and the arm at
    xi[6:] at t, cruising at its rates: the contact time is where verify's gap crosses 0 (a root
    search, no linearisation). Returns (Resimulation, the problem on that flight, contact time)."""
    Q = problem.with_flight(FreeFlight.through(xi[:6], t, problem.model.gravity))
    th, thd = np.asarray(xi[6:8]), np.asarray(xi[8:10])
    arm = lambda tc: (tuple(th + thd * (tc - t)), tuple(thd))
    gap = lambda tc: resimulate(Q, tc, *arm(tc)).gap
    # the gap changes sign where the bat meets the boundary (and again where the centre crosses the
    # bat's line, where the side flips): bracket the crossing nearest the planned hit, stepping
    # out from it by half a millisecond on both sides
    tc = None
    sides = {-1: (t, gap(t)), 1: (t, gap(t))}
    if sides[1][1] == 0.0:
        tc = t
    for k in range(1, 41):
        for side in (-1, 1):
            a, ga = sides[side]
            b = t + side * 0.5e-3 * k
            gb = gap(b)
            if np.sign(gb) != np.sign(ga):
                tc = brentq(gap, min(a, b), max(a, b), xtol=1e-14, rtol=4 * np.finfo(float).eps)
                break
            sides[side] = (b, gb)
        if tc is not None:
            break
    return resimulate(Q, tc, *arm(tc)), Q, tc


def vertical_miss(problem, t, xi):
    """Height of the re-simulated flight at the target's x minus the target's [m]."""
    sim, Q, tc = hit_of(problem, t, xi)
    x, y = (float(v) for v in Q.flight.at(tc)[:2])
    (Vx, Vy), (dx, dy), g = sim.velocity_after, problem.task.target, problem.model.gravity
    tau = (dx - x) / Vx
    return y + Vy * tau - 0.5 * g * tau * tau - dy


def xi_of(problem, plan):
    return np.array([*(float(v) for v in problem.flight.at(plan.t_hit)), *plan.theta, *plan.theta_dot])


def reference_gradient(problem, plan, h=1e-6):
    """dm/dxi by central differences of the re-simulation: the vertical miss times cos(gamma) of
    the nominal flight at the target (the first-order closest approach)."""
    xi0 = xi_of(problem, plan)
    d = np.array([(vertical_miss(problem, plan.t_hit, xi0 + h * e) - vertical_miss(problem, plan.t_hit, xi0 - h * e))
                  / (2 * h) for e in np.eye(10)])
    sim, _, _ = hit_of(problem, plan.t_hit, xi0)
    Vx, Vy = sim.velocity_after
    vy_t = Vy - problem.model.gravity * sim.flight_time
    return d * Vx / math.hypot(Vx, vy_t)


def sigma_of(problem, t):
    S = np.zeros((10, 10))
    S[:6, :6] = problem.uncertainty.object_cov_at(t)
    S[6:, 6:] = np.array(problem.uncertainty.arm_cov)
    return S


def monte_carlo_rms(problem, plan, n=300, seed=0):
    """RMS closest approach to the target [m] of n hits drawn from the problem's uncertainty, each
    re-simulated with its own contact time."""
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(sigma_of(problem, plan.t_hit) + 1e-18 * np.eye(10))
    xi0 = xi_of(problem, plan)
    misses = [hit_of(problem, plan.t_hit, xi0 + L @ rng.standard_normal(10))[0].target_error for _ in range(n)]
    return float(np.sqrt(np.mean(np.square(misses))))


# --- the linearisation -----------------------------------------------------------------------------

CASES = [(f, 0.0) for f in EXAMPLE_FILES] + [("fig5_6_ellipse.toml", 0.3), ("fig8b_hexagon.toml", 0.3)]


@pytest.mark.parametrize("name,mu", CASES)
def test_the_predicted_spread_is_the_gradient_of_the_resimulated_miss(name, mu):
    """The plan's spread is sqrt(J Sigma J^T) with J the derivative of the re-simulated miss
    (finite differences, contact time by root search), for every shape, with and without
    friction, and for every component of the state. Catches: a wrong sign in the implicit
    contact (d(s, delta)/dxi), the hit-time shift left out (the arm and object errors would move
    the contact but not the time), the vertical miss reported as the closest approach (no
    cos(gamma)), a friction mode's impulse differentiated in the wrong mode, a covariance entry
    placed on the wrong component."""
    P = example(name).with_task(friction=mu)
    # Ipopt: its solves do not depend on what was solved before (the SQP default's do, in the last
    # digit: measured 5e-16 rad/s after other solves), so "the choice does not move" is exact
    plan = solve(P, "nlp", "min-energy", solver="ipopt")
    assert plan.ok
    J = reference_gradient(P, plan)
    assert np.all(np.isfinite(J)) and np.max(np.abs(J)) > 0.01
    # a covariance that weights each component differently, with correlations inside each block
    # (the object's and the arm's errors are independent)
    rng = np.random.default_rng(1)
    S = np.zeros((10, 10))
    for sl, std in ((slice(0, 6), OBJECT_STD), (slice(6, 10), ARM_STD)):
        A = rng.standard_normal((len(std), len(std))) * np.array(std)[:, None]
        S[sl, sl] = A @ A.T
    Q = P.with_uncertainty(S[:6, :6], S[6:, 6:])
    plan_q = solve(Q, "nlp", "min-energy", solver="ipopt")
    np.testing.assert_allclose(plan_q.theta_dot, plan.theta_dot, rtol=0, atol=0)   # the choice does not move
    assert plan_q.spread == pytest.approx(math.sqrt(J @ S @ J), rel=1e-5)
    # one component at a time: each entry of J (the batch evaluation the discretised planner uses,
    # at the NLP's contact parameter)
    state = plan.solver_state
    for k in range(10):
        e = np.zeros(10)
        e[k] = 1.0
        one = P.with_uncertainty(np.diag(e[:6]), np.diag(e[6:]))
        squared = squared_miss(one, [plan.t_hit], xi_of(P, plan)[None, :], [state["x"][0]], [state["shape_params"]],
                               [state["mode"]])
        assert math.sqrt(squared[0]) == pytest.approx(abs(J[k]), rel=1e-5, abs=1e-9), k


def test_the_discretised_spread_equals_the_nlp_spread_at_the_same_state():
    """Both planners report the same spread for the same hit state: the discretised planner's
    batch evaluation (numpy columns through the CasADi map) and the NLP's inlined symbols are the
    same function. Catches: the batch evaluation misaligning states and columns, the contact
    parameter of a polygon's vertex mapped wrongly to the NLP's normal angle."""
    for name in EXAMPLE_FILES:
        P = example(name)
        plan = solve(P, "discretised", "min-energy")
        ref = reference_gradient(P, plan)
        assert plan.spread == pytest.approx(math.sqrt(ref @ sigma_of(P, plan.t_hit) @ ref), rel=1e-5), name


def test_the_object_covariance_is_carried_to_the_hit_time():
    """A covariance given at time t_c is carried to the hit by the drag-free flight: Phi Sigma
    Phi^T equals the sample covariance of states drawn at t_c and flown to t_hit by FreeFlight.
    Catches: the transition transposed, angle and spin not coupled, gravity counted twice."""
    P = default_problem()
    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6)) * np.array(OBJECT_STD)
    S0 = A @ A.T
    Q = P.with_uncertainty(S0, object_time=0.1)
    x0 = np.array(P.flight.at(0.1), dtype=float)
    samples = x0 + rng.multivariate_normal(np.zeros(6), S0, size=20000)
    flown = np.array([FreeFlight.through(s, 0.1, P.model.gravity).at(0.4) for s in samples], dtype=float)
    np.testing.assert_allclose(Q.uncertainty.object_cov_at(0.4), np.cov(flown.T), rtol=0.05,
                               atol=0.05 * np.sqrt(np.outer(np.diag(np.cov(flown.T)), np.diag(np.cov(flown.T)))).max())
    # at the hit (object_time None) the covariance is taken as given, whatever the hit time
    assert np.array_equal(P.with_uncertainty(S0).uncertainty.object_cov_at(0.4), S0)


# --- the NLP's robust cost ---------------------------------------------------------------------------

@pytest.mark.parametrize("name,mu,free_time", [("fig5_6_ellipse.toml", 0.0, False), ("fig8b_hexagon.toml", 0.0, True),
                                               ("fig8b_hexagon.toml", 0.3, False), ("capsule.toml", 0.0, True)])
def test_the_robust_cost_and_its_derivatives_against_finite_differences(name, mu, free_time):
    """The NLP's robust cost E + w J Sigma J^T: its exact gradient (CasADi) against central
    differences of the cost itself, at the robust optimum and at a point off it; and its value
    against E + w J_ref Sigma J_ref^T with J_ref from the re-simulation. Fixed and free hit time,
    with friction. Catches: a non-smooth expression in the cost (an if_else of a friction mode, a
    max) whose derivative Ipopt would get wrong, the carried covariance's dependence on a free
    hit time left out, the weight or the covariance parameters passed in the wrong order."""
    P = example(name).with_task(friction=mu).with_uncertainty(object_time=0.0)
    planner = "nlp-free-time" if free_time else "nlp"
    plan = solve(P, planner, "robust")
    assert plan.ok and plan.refinement == "refined"
    state = plan.solver_state
    st = Structure(**{**structure(P.with_settings(selection="robust"), free_time, False, state["mode"]).__dict__})
    assert st.robust
    z, p, cost, _, extra = _model(st)
    f = ca.Function("f", [z, p], [cost, ca.gradient(cost, z), extra[5]])
    z0, p0 = np.array(state["x"], dtype=float), np.array(state["p"], dtype=float)
    rng = np.random.default_rng(0)
    for point in (z0, z0 + 1e-3 * rng.standard_normal(len(z0)) * np.maximum(1.0, np.abs(z0))):
        c, grad, _ = (np.array(v, dtype=float).ravel() for v in f(point, p0))
        h = 1e-6
        fd = np.array([(float(f(point + h * e, p0)[0]) - float(f(point - h * e, p0)[0])) / (2 * h)
                       for e in np.eye(len(point))])
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(fd)))
    c, _, E = (float(np.array(v).ravel()[0]) for v in f(z0, p0))
    J = reference_gradient(P, plan)
    assert c == pytest.approx(E + P.uncertainty.weight * J @ sigma_of(P, plan.t_hit) @ J, rel=1e-6)


# --- selection: robust picks are measurably less sensitive -------------------------------------------

#: (example, mu, planner, options): cases where the min-energy hit is sensitive, and why (the
#: contributions J_k^2 Sigma_kk to E[m^2] at the default uncertainty, from the re-simulation)
ROBUST_CASES = [
    # the default throw over the whole scan: minimum energy is the late hit at 0.42 s (0.31 s of
    # flight after it), where the ellipse's 0.02 rad orientation error alone gives 458 mm^2 and
    # theta2_dot's 144; robust keeps 0.38 s (0.23 s of flight): 212 and 79 mm^2
    ("fig5_6_ellipse.toml", 0.0, "discretised-min-energy", {}),
    # the hexagon at Fig. 8b's hit time: the min-energy hit's miss depends on the hexagon's
    # orientation (283 mm^2) and on theta1 (214); robust pays 1.7 J for a contact where the
    # orientation hardly matters (2 mm^2) and theta1 less (81)
    ("fig8b_hexagon.toml", 0.0, "nlp", {}),
    # the Fig. 7 polygon, hit time free: minimum energy waits until 0.54 s and sends the object up
    # steeply from a contact where the orientation error alone makes 142 mm of spread; robust
    # hits at 0.44 s, flat and fast (18 mm in all)
    ("fig7_polygon.toml", 0.0, "nlp-free-time", {}),
    # with friction: the ball, hit time free; minimum energy waits for a later hit with 0.56 s of
    # flight, where theta2_dot's error gives 854 mm^2; robust hits earlier, 0.27 s of flight, 55
    ("fig8a_pingpong.toml", 0.3, "nlp-free-time", {}),
    # with friction: the capsule over the whole scan; minimum energy slides along the bat at a
    # contact where the orientation error gives 8900 mm^2, robust takes a hit that sticks (3500)
    ("capsule.toml", 0.3, "discretised-min-energy", {}),
]


@pytest.mark.parametrize("name,mu,planner,options", ROBUST_CASES)
def test_robust_selection_picks_a_hit_that_misses_less_in_monte_carlo(name, mu, planner, options):
    """Robust against min-energy selection on the same problem: the robust plan's Monte Carlo
    spread at the target (states drawn from the uncertainty, each hit re-simulated with its own
    contact time, the same draws for both) is smaller by more than the sampling error, and each
    plan's predicted spread agrees with its Monte Carlo within 10 % (the linearisation holds at
    the default uncertainty). Both plans verify. Catches: a robust selection that ignores the
    spread (same plan), that maximises it (sign), whose prediction is not what a simulation sees,
    or that trades feasibility for it (an unverified plan)."""
    P = example(name).with_task(friction=mu)
    plain = solve(P, planner, "min-energy", **options)
    robust = solve(P, planner, "robust", **options)
    assert plain.ok and robust.ok
    assert plain.selection == "min-energy" and robust.selection == "robust"
    assert robust.target_error < 1e-3 and plain.target_error < 1e-3
    mc_plain, mc_robust = monte_carlo_rms(P, plain), monte_carlo_rms(P, robust)
    # 300 draws: the RMS's relative standard error is about 1/sqrt(2 * 300) = 4 %
    assert mc_robust < 0.85 * mc_plain, (mc_robust, mc_plain)
    for plan, mc in ((plain, mc_plain), (robust, mc_robust)):
        assert plan.spread == pytest.approx(mc, rel=0.10)
    # robust pays in energy for its spread, never the other way round
    assert robust.energy >= plain.energy - 1e-9
    w = P.uncertainty.weight
    assert robust.energy + w * robust.spread ** 2 <= plain.energy + w * plain.spread ** 2 + 1e-9


#: (example or None for the default problem, hit time [s], what the robust choice must be): at
#: 0.42 s on the default throw the least-cost state is the minimum-energy one at its minimum-energy
#: rate; on the Fig. 7 polygon at 0.555 s it is another pose (2.7 J more) at a rate inside its
#: interval, and on the Fig. 8b hexagon at 0.305 s the minimum-energy pose at another rate
ROBUST_CHOICES = [(None, 0.42, "same"), ("fig7_polygon.toml", 0.555, "other pose"),
                  ("fig8b_hexagon.toml", 0.305, "other rate")]


@pytest.mark.parametrize("name,t,kind", ROBUST_CHOICES)
def test_the_robust_discretised_choice_is_the_least_cost_state(name, t, kind):
    """At a fixed hit time the robust discretised plan is the candidate of least E + w E[m^2]
    among every feasible state at its minimum-energy rate and at ROBUST_RATES rates evenly across
    its feasible interval [eta_a, eta_b], scored here by re-simulating each candidate's plan (J
    from the re-simulation). Cases where that is the minimum-energy choice and where it is not
    (another pose; another rate of the same pose), told apart here from the reference itself.
    Catches: the score taken over infeasible states, the argmin taken on energy alone (or the
    minimum-energy rate always kept), states, rates and scores misaligned, a rate off the
    state's line (25), a pruning of states that drops the winner."""
    from dataclasses import replace

    from bat_opt.candidates import ROBUST_RATES, evaluate, state_energy, state_plan

    P = default_problem() if name is None else example(name).with_task(hit_time=None)
    st = evaluate(P, [t])
    idx = np.nonzero(st.feasible)[0]
    assert len(idx) >= 2
    best = (math.inf, None, None, None)
    for i in idx:
        rates = [st.theta1_dot[i], *np.linspace(st.eta_a[i], st.eta_b[i], ROBUST_RATES)]
        for r in rates:
            one = replace(st, theta1_dot=np.where(np.arange(len(st.theta1_dot)) == i, r, st.theta1_dot))
            e = float(state_energy(P, one, np.array([i]))[0])
            cand = state_plan(P, one, int(i), "ref", e, spread=0.0)
            J = reference_gradient(P, cand)
            cost = e + P.uncertainty.weight * J @ sigma_of(P, t) @ J
            if cost < best[0]:
                best = (cost, cand, i, r)
    cost, cand, i_best, r_best = best
    E_all = state_energy(P, st, idx)
    i_min = idx[int(np.argmin(E_all))]
    got = {"same": (i_best == i_min and r_best == st.theta1_dot[i_best]),
           "other pose": st.theta1[i_best] != st.theta1[i_min] or st.theta2[i_best] != st.theta2[i_min],
           "other rate": (i_best == i_min and r_best != st.theta1_dot[i_best])}
    assert got[kind], (kind, i_best, i_min, r_best)
    plan = solve(P, "discretised", "robust", hit_time=t)
    assert plan.ok
    assert plan.theta == cand.theta
    assert plan.theta_dot == pytest.approx(cand.theta_dot, rel=1e-12)
    assert plan.energy + P.uncertainty.weight * plan.spread ** 2 == pytest.approx(cost, rel=1e-6)
    if kind != "same":
        plain = solve(P, "discretised", "min-energy", hit_time=t)
        assert plain.ok and plan.energy > plain.energy + 1e-3 and plan.theta_dot != plain.theta_dot


# --- min-energy selection is unchanged ----------------------------------------------------------------

#: (example, planner): the problems whose min-energy plans were once pinned to the last digit from
#: commit 87ec685 (before robust selection existed), frictionless (the frictional ones are held to a
#: brute force in test_friction_planning)
MIN_ENERGY_CASES = [(None, "discretised"), (None, "discretised-min-energy"), ("fig7_polygon.toml", "discretised"),
                    ("fig7_polygon.toml", "discretised-min-energy"), ("fig8a_pingpong.toml", "discretised"),
                    ("fig8b_hexagon.toml", "discretised"), ("capsule.toml", "discretised"),
                    ("capsule.toml", "discretised-min-energy")]


@pytest.mark.parametrize("name,planner", MIN_ENERGY_CASES)
def test_min_energy_plans_are_the_brute_force_minimum_at_their_hit_time(name, planner):
    """selection = "min-energy" (the default) plans the least energy over every candidate pose at
    its hit time, by brute force: on each pose's line (25) a grid of 1601 theta1_dot over
    [-Omega_1, Omega_1], each tested against the paper's inequalities (26)-(31) by
    test_properties' _brute_margin (no velocity_set, no eta_c), E from the hand-built energy
    (test_properties' hand_mass_matrix). No grid rate the brute force proves feasible has less
    energy than the plan (beyond 1e-9 J of round-off), and the plan's own rate is not proved
    infeasible; its energy is the hand energy of its state. (This replaces values pinned to the
    last digit from an older commit, which change with the math library and were the only check
    of eta_c.) Catches: the spread's computation or the selection's plumbing changing the
    minimum-energy choice, eta_c or the nearest feasible rate wrong, a feasible pose dropped."""
    from bat_opt.candidates import evaluate
    from test_properties import _brute_margin, hand_mass_matrix

    P = default_problem() if name is None else example(name)
    plan = get_planner(planner).solve(P)
    assert plan.ok and plan.selection == "min-energy" and plan.spread > 0
    arm, g, q0 = P.arm, P.model.gravity, P.task.initial_pose
    assert arm == ARM and P.swing_eps == (0.0, 0.0)   # _brute_margin's arm and (29)

    def hand_E(th1, th2, x, y):
        U = g * ((arm.m1 * arm.d1 + (arm.m2 + arm.mb) * arm.l1) * np.sin(th1)
                 + (arm.m2 * arm.d2 + arm.mb * arm.db) * np.sin(th1 + th2))
        M = hand_mass_matrix(arm, th1, th2)
        return 0.5 * (M[0, 0] * x * x + 2 * M[0, 1] * x * y + M[1, 1] * y * y) + U

    th, thd = plan.theta, plan.theta_dot
    assert plan.energy == pytest.approx(hand_E(*th, *thd), abs=1e-9)
    budget = P.swing_budget(plan.t_hit)
    st = evaluate(P, [plan.t_hit])
    grid = np.linspace(-arm.omega[0], arm.omega[0], 1601)
    best, poses = math.inf, 0
    for i in range(len(st.theta1)):
        dt1, dt2 = st.theta1[i] - q0[0], st.theta2[i] - q0[1]
        m, h = _brute_margin(grid, dt1, dt2, st.lam1[i], st.lam2[i], budget)
        ok = m > 0
        if ok.any():
            poses += 1
            x = grid[ok]
            best = min(best, float(np.min(hand_E(st.theta1[i], st.theta2[i], x, st.lam1[i] + st.lam2[i] * x))))
    assert poses >= 1
    assert plan.energy <= best + 1e-9, (plan.energy, best)
    # the plan's rate on its own line
    i = int(np.argmin(np.abs(st.theta1 - th[0]) + np.abs(st.theta2 - th[1]) + np.abs(st.lam1 + st.lam2 * thd[0] - thd[1])))
    m, h = _brute_margin(thd[0], th[0] - q0[0], th[1] - q0[1], st.lam1[i], st.lam2[i], budget)
    assert m[0] >= -h


@pytest.mark.parametrize("planner", ["discretised-min-energy", "nlp", "nlp-free-time"])
def test_min_energy_plans_do_not_depend_on_the_uncertainty(planner):
    """With selection = "min-energy" a hundredfold uncertainty changes the spread only, not one
    digit of the plan, in both planners. Catches: the NLP's cost taking the robust term when it
    should not, starts ordered by the robust score under min-energy."""
    for name in ("fig5_6_ellipse.toml", "fig8b_hexagon.toml"):
        P = example(name)
        big = P.with_uncertainty(100 * np.array(P.uncertainty.object_cov), 100 * np.array(P.uncertainty.arm_cov))
        pl = get_planner(planner)
        # Ipopt for the NLPs: the SQP default's solves move in the last digit with what it solved
        # before, which is not what this compares
        o = pl.Options(solver="ipopt") if "solver" in pl.Options.__dataclass_fields__ else None
        a, b = pl.solve(P, o), pl.solve(big, o)
        assert (a.t_hit, a.theta, a.theta_dot, a.energy) == (b.t_hit, b.theta, b.theta_dot, b.energy)
        assert b.spread == pytest.approx(10 * a.spread, rel=1e-9)


# --- input --------------------------------------------------------------------------------------------

def test_a_bad_selection_is_one_line_naming_key_value_and_choices():
    """Catches: an unknown selection silently planning by energy."""
    data = problem_data(None)
    data.setdefault("planner", {})["selection"] = "safest"
    with pytest.raises(ProblemError) as e:
        problem_from_dict(data)
    assert str(e.value) == 'planner.selection = "safest": must be one of "min-energy", "robust"'


@pytest.mark.parametrize("obj,arm,why", [
    (np.eye(5), None, "has shape (5, 5), must be 6x6"),
    (np.triu(np.ones((6, 6))), None, "must be symmetric"),
    (-np.eye(6), None, "must be positive semi-definite"),
    (None, np.full((4, 4), np.nan), "must be finite"),
])
def test_a_bad_covariance_is_an_error_naming_it(obj, arm, why):
    """Catches: a covariance that cannot be one (wrong size, asymmetric, negative, NaN) accepted
    and turned into a meaningless spread."""
    with pytest.raises(ProblemError, match=re.escape(why)):
        default_problem().with_uncertainty(obj, arm)


def test_the_cli_takes_selection_and_reports_selection_and_spread(run):
    """bat-opt solve --selection robust --json has the selection and the spread; a bad value is
    exit 2. Catches: the flag parsed but not applied, the JSON missing the new fields."""
    import json

    code, out, _ = run("solve", str(EXAMPLES / "fig8b_hexagon.toml"), "--planner", "nlp", "--selection", "robust",
                       "--json")
    d = json.loads(out)
    assert code == 0 and d["selection"] == "robust" and 0 < d["spread"] < 0.05
    code, out, _ = run("solve", str(EXAMPLES / "fig8b_hexagon.toml"), "--planner", "nlp", "--json")
    d2 = json.loads(out)
    assert d2["selection"] == "min-energy" and d2["spread"] > d["spread"]
    code, _, err = run("solve", "--selection", "best")
    assert code == 2 and err.strip().splitlines()[-1].startswith("bat-opt: error: argument --selection: invalid choice")


def test_poses_refuses_selection(run):
    """poses lists every feasible pose and chooses none. Catches: --selection silently ignored."""
    code, _, err = run("poses", "--time", "0.38", "--selection", "robust")
    assert code == 2 and err.strip() == "bat-opt: error: --selection robust: does not apply to poses, which lists " \
                                       "every feasible pose without choosing one"


def test_robust_and_min_energy_each_win_on_their_own_cost_over_random_problems():
    """Over seeded random problems, the discretised scan's robust plan never costs more in
    E + w E[m^2] than its min-energy plan, and never has less energy: the min-energy state is one
    of the robust candidates, and the min-energy plan is the least E over a set that contains the
    robust one. Catches: candidates, rates and scores misaligned, the robust argmin over a
    different set than the min-energy one, a score taken before the rate it belongs to."""
    from bat_opt.analysis.random_problems import random_problems

    w = default_problem().uncertainty.weight
    compared = 0
    for P in random_problems(40, seed=3):
        a = solve(P, "discretised-min-energy", "min-energy")
        b = solve(P, "discretised-min-energy", "robust")
        assert a.ok == b.ok
        if not a.ok:
            continue
        compared += 1
        assert b.energy >= a.energy - 1e-12
        assert b.energy + w * b.spread ** 2 <= a.energy + w * a.spread ** 2 + 1e-9
    assert compared >= 5
