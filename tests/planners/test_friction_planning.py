"""Planning with Coulomb friction at the bat (issue: frictional impact), checked against
references that share no code with the planners' impact modes: an impulse-space stepping of the
impact, a brute-force grid of joint rates, and the frictionless planners at mu = 0."""

import math
from dataclasses import replace

import numpy as np
import pytest

from bat_opt.candidates import evaluate, state_energy
from bat_opt.model.arm import energy, point_velocity
from bat_opt.model.friction import NLP_MODES, frictional_impact
from bat_opt.model.swing import velocity_set
from bat_opt.planners import get_planner
from bat_opt.problem import default_problem, load_problem
from bat_opt.verify import _effective_W, resimulate
from conftest import EXAMPLES

EXAMPLE_FILES = ["fig5_6_ellipse.toml", "fig7_polygon.toml", "fig8a_pingpong.toml", "fig8b_hexagon.toml",
                 "capsule.toml"]


def with_mu(problem, mu, **task):
    return problem.with_task(friction=mu, **task)


def stepped_impact(u_n, u_t, K, mu, e, steps=2000):
    """The impulse (p_n, p_t) on the object of an impact stepped in the normal impulse: Coulomb's
    slope from the current slip (stick when u_t is 0 and the cone admits it), the slip's zero
    crossing and the end of restitution found inside a step. No closed form of the modes."""
    K = np.asarray(K, dtype=float)
    dp = (1.0 + e) * abs(u_n) / K[0, 0] / steps
    u, p = np.array([u_n, u_t], dtype=float), np.zeros(2)
    work_c, work_r = 0.0, 0.0
    while True:
        if u[1] != 0.0:
            r = -mu * math.copysign(1.0, u[1])
        elif abs(K[0, 1]) <= mu * K[1, 1]:
            r = -K[0, 1] / K[1, 1]
        else:
            r = -mu * math.copysign(1.0, K[0, 1])
        du = K @ np.array([1.0, r])
        h, event = dp, None
        if u[1] != 0.0 and u[1] * (u[1] + du[1] * h) < 0:      # the slip stops inside the step
            h, event = -u[1] / du[1], 1
        if u[0] < 0 < u[0] + du[0] * h:                       # compression ends inside the step
            h, event = -u[0] / du[0], 0
        w = h * (u[0] + 0.5 * du[0] * h)                      # u_n is linear in the step
        if u[0] >= 0 and work_r + w >= e * e * work_c:        # restitution ends inside the step
            a, b, c = 0.5 * du[0], u[0], -(e * e * work_c - work_r)
            h = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a) if a > 0 else -c / b
            return p + h * np.array([1.0, r])
        if u[0] < 0:
            work_c -= w
        else:
            work_r += w
        p = p + h * np.array([1.0, r])
        u = u + h * du
        if event is not None:       # the event's component is 0 exactly (no Zeno steps of 1e-322)
            u[event] = 0.0


def test_stepped_impact_reproduces_the_frictionless_impulse():
    """The reference itself: at mu = 0 it gives (8), -(1 + e) u_n / K_nn (a wrong work split or a
    restitution end off by one step would show)."""
    p = stepped_impact(-2.0, 0.7, [[1.3, 0.4], [0.4, 2.0]], 0.0, 0.6)
    assert p[1] == 0.0
    assert p[0] == pytest.approx(1.6 * 2.0 / 1.3, rel=1e-9)


def independent_miss(problem, plan):
    """The plan's hit re-simulated with the stepped impact and W built from matrices (bat_opt.verify's
    geometry and W, not the model's impact modes), then ballistic flight sampled finely: the
    closest approach of the centre to the target [m]."""
    P = problem
    sim = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    x, y, Vx, Vy, phi, w = (float(v) for v in P.flight.at(plan.t_hit))
    n = np.array(sim.contact_normal)
    t = np.array([-n[1], n[0]])
    r = np.array(sim.contact_point) - np.array([x, y])
    W = _effective_W(P.arm, *plan.theta, sim.a, P.object.mass, P.object.inertia, *r, "rigid")
    v_o = np.array([Vx - w * r[1], Vy + w * r[0]])
    v_b = np.array(point_velocity(P.arm, *plan.theta, *plan.theta_dot, sim.a))
    u = v_o - v_b
    B = np.stack([n, t])
    p_n, p_t = stepped_impact(u @ n, u @ t, B @ W @ B.T, P.task.friction, P.task.restitution)
    V = np.array([Vx, Vy]) + (p_n * n + p_t * t) / P.object.mass
    # closest approach: the minimum of a fine sampling, refined by golden-section search
    f = lambda s: math.hypot(x + V[0] * s - P.task.target[0], y + V[1] * s - 0.5 * P.model.gravity * s * s - P.task.target[1])
    s = np.linspace(0.0, 3.0, 30001)
    k = int(np.argmin([f(v) for v in s]))
    a, b = s[max(k - 1, 0)], s[min(k + 1, len(s) - 1)]
    for _ in range(80):
        c, d = b - 0.618 * (b - a), a + 0.618 * (b - a)
        a, b = (a, d) if f(c) < f(d) else (c, b)
    return f(0.5 * (a + b))


@pytest.fixture(scope="module")
def plans():
    """Plans of both planners on every example at mu = 0.1 and 0.4."""
    out = {}
    for f in EXAMPLE_FILES:
        base = load_problem(EXAMPLES / f)
        for mu in (0.1, 0.4):
            P = with_mu(base, mu)
            d = get_planner("discretised").solve(P)
            n = get_planner("nlp").solve(P)
            out[(f, mu)] = (P, d, n)
    return out


def test_every_frictional_plan_reaches_the_target_by_an_independent_impact(plans):
    """Every plan with friction, re-simulated with the stepped impact, passes within 1 mm (in fact
    1 nm) of the target (a flipped tangent, a wrong slip direction or an impulse that ignores K_nt would miss
    by centimetres); and most problems have plans, so the check is not vacuous."""
    checked = 0
    for (f, mu), (P, d, n) in plans.items():
        for plan in (d, n):
            if plan.ok:
                assert plan.target_error <= 1e-3
                # the 1 mm, and far tighter: the stepped impact is exact on each segment, so
                # it agrees to rounding (3e-13 m measured); a wrong e^2 or slope in one mode's
                # closed form would show as micrometres to millimetres here
                assert independent_miss(P, plan) <= 1e-9, (f, mu, plan.planner)
                assert plan.impact_mode in ("slide", "stick", "slide-stick", "slide-reverse")
                checked += 1
    assert checked >= 14


def test_nlp_finds_a_plan_wherever_the_discretised_does_and_never_costs_more(plans):
    """NLP against the discretised planner at the same hit time, with friction: a mode index that
    does not match its start, or guards that exclude the start, would lose plans or raise energy."""
    for key, (P, d, n) in plans.items():
        if d.ok:
            assert n.ok, key
            assert n.t_hit == d.t_hit
            assert n.energy <= d.energy + 1e-9, key


def test_the_nlp_point_takes_the_mode_it_was_solved_in(plans):
    """A refined NLP plan's re-simulated impact goes through the mode whose guards the NLP imposed
    (guards with a wrong sign would let the solver leave its mode, and its impulse formula would
    then not be the physics)."""
    seen = 0
    for key, (P, d, n) in plans.items():
        if n.ok and n.refinement == "refined":
            assert n.impact_mode == NLP_MODES[n.solver_state["mode"]].sequence, key
            seen += 1
    assert seen >= 6


def test_zero_friction_is_the_frictionless_planner_exactly():
    """friction = 0 given explicitly plans exactly what the paper's frictionless pipeline plans
    (a friction path that leaks into mu = 0 would change some digit)."""
    P = default_problem()
    for name in ("discretised", "nlp"):
        a = get_planner(name).solve(P).to_dict()
        b = get_planner(name).solve(with_mu(P, 0.0)).to_dict()
        for d in (a, b):
            d.pop("solve_time_s")
        assert a == b


def test_friction_changes_the_plan():
    """With mu > 0 the plan differs from the frictionless one (a friction field that the
    planners never read would leave it unchanged) and reports its impact mode."""
    P = default_problem()
    a = get_planner("discretised").solve(P.with_task(hit_time=0.43))
    b = get_planner("discretised").solve(with_mu(P, 0.3, hit_time=0.43))
    assert a.ok and b.ok
    assert a.impact_mode == "frictionless" and b.impact_mode != "frictionless"
    assert abs(a.energy - b.energy) > 1e-3


def brute_force_pose_minimum(P, st, i, n1=241, n2=801):
    """The minimum energy over joint rates that send the object to the target at the pose of state
    ``i`` and pass (26), (31) and Omega: a grid of theta1_dot, on each a grid of theta2_dot
    searched for sign changes of the task residual (the forward impact, vectorised; the stepped
    reference checks it elsewhere), with no mode inverse and no flight-time parametrisation.
    Returns (minimum energy [J], number of feasible grid roots)."""
    arm = P.arm
    t = float(st.times[st.ti[i]])
    th1, th2, a = float(st.theta1[i]), float(st.theta2[i]), float(st.a[i])
    n = np.array([st.nx[i], st.ny[i]])
    tt = np.array([-n[1], n[0]])
    r = np.array([st.rx[i], st.ry[i]])
    x, y, Vx, Vy, phi, w = (float(v) for v in P.flight.at(t))
    W = _effective_W(arm, th1, th2, a, P.object.mass, P.object.inertia, *r, "rigid")
    B = np.stack([n, tt])
    K = B @ W @ B.T
    w1, w2 = arm.omega
    T1, T2 = np.meshgrid(np.linspace(-w1, w1, n1), np.linspace(-w2, w2, n2), indexing="ij")
    vbx, vby = point_velocity(arm, th1, th2, T1, T2, a)
    ux, uy = Vx - w * r[1] - vbx, Vy + w * r[0] - vby
    u_n, u_t = ux * n[0] + uy * n[1], ux * tt[0] + uy * tt[1]
    imp = frictional_impact(np.minimum(u_n, -1e-12), u_t, K[0, 0], K[0, 1], K[1, 1], P.task.friction,
                            P.task.restitution)
    Vpx = Vx + (imp.p_n * n[0] + imp.p_t * tt[0]) / P.object.mass
    Vpy = Vy + (imp.p_n * n[1] + imp.p_t * tt[1]) / P.object.mass
    qx, qy = P.task.target[0] - x, P.task.target[1] - y
    R = qy * Vpx**2 - Vpx * Vpy * qx + 0.5 * P.model.gravity * qx * qx
    ok = (u_n < 0) & (qx * Vpx > 0)
    cross = ok[:, :-1] & ok[:, 1:] & (np.sign(R[:, :-1]) != np.sign(R[:, 1:]))
    ia, ja = np.nonzero(cross)
    f = R[ia, ja] / (R[ia, ja] - R[ia, ja + 1])
    x1 = T1[ia, ja]
    x2 = T2[ia, ja] + f * (T2[ia, ja + 1] - T2[ia, ja])
    q0 = P.task.initial_pose
    lo, hi, okv = velocity_set(arm, th1 - q0[0], th2 - q0[1], x2, np.zeros_like(x2), P.swing_budget(t),
                               P.swing_eps)
    feas = np.any(okv & (lo <= x1[:, None]) & (x1[:, None] <= hi), axis=-1)
    if not feas.any():
        return math.inf, 0
    E = energy(arm, th1, th2, x1[feas], x2[feas], P.model.energy, P.model.gravity)
    return float(np.min(E)), int(feas.sum())


@pytest.mark.parametrize("f,mu,t", [("fig5_6_ellipse.toml", 0.3, 0.43), ("fig8a_pingpong.toml", 0.3, 0.45),
                                    ("fig5_6_ellipse.toml", 0.1, 0.415)])
def test_discretised_states_reach_the_brute_force_minimum_at_their_pose(f, mu, t):
    """At the poses the discretised planner keeps, its best state is within the grids' resolution
    of a brute-force search over joint rates (a missing impact mode, root or slip direction would
    leave it far above), and no state beats the brute force by more than that (a state that does
    not reach the target would)."""
    P = with_mu(load_problem(EXAMPLES / f), mu, hit_time=t)
    st = evaluate(P, [t])
    feas = np.nonzero(st.feasible)[0]
    assert len(feas)
    E = state_energy(P, st, feas)
    poses = {}
    for i, e in zip(feas, E):
        key = (int(st.config[i]), float(st.s[i]), int(st.branch[i]))
        poses.setdefault(key, []).append((e, i))
    compared = 0
    for key in sorted(poses, key=lambda k: min(poses[k])[0])[:4]:
        e_plan, i = min(poses[key])
        e_bf, count = brute_force_pose_minimum(P, st, i)
        assert count > 0
        # the grids: theta1_dot every 0.007 rad/s, and the planner's 64 flight times; E changes
        # by at most about 0.02 J over one step of either
        assert e_plan <= e_bf + 0.02, (key, e_plan, e_bf)
        assert e_plan >= e_bf - 0.02, (key, e_plan, e_bf)
        compared += 1
    assert compared >= 2


@pytest.mark.parametrize("name,mu", [(None, 0.3), ("fig7_polygon.toml", 0.4), ("capsule.toml", 0.3),
                                     ("fig8b_hexagon.toml", 0.1)])
def test_the_frictional_resimulation_is_impulse_momentum_by_hand(name, mu):
    """Bug caught: the re-simulation's spin change with its sign flipped (omega+ 17.07 -> 2.93
    rad/s on the default problem at mu = 0.3 passed the suite: the target check sees only the
    centre's velocity), the tangential impulse along -t, or the impulse's lever arm taken from
    the bat's side. Reference, sharing nothing with bat_opt.verify: the drag-free throw's state at
    t_hit written out, K = I/m_o + r_perp r_perp^T / sigma_o + J M^-1 J^T with M and J of the
    bodies (test_properties' hand_mass_matrix and hand_contact_jacobian), the stepped impact for
    P, then V+ = V + P / m_o and omega+ = omega + (r x P) / sigma_o. Checked as well by the
    angular momentum about the contact point, which the impulse cannot change:
    sigma_o omega + m_o (c - p) x V is the same before and after."""
    from test_properties import hand_contact_jacobian, hand_mass_matrix

    P = with_mu(default_problem() if name is None else load_problem(EXAMPLES / name), mu)
    plan = get_planner("discretised").solve(P)
    assert plan.ok
    fl = P.flight
    t, g = plan.t_hit, P.model.gravity
    c = np.array([fl.position[0] + fl.velocity[0] * t, fl.position[1] + fl.velocity[1] * t - 0.5 * g * t * t])
    V = np.array([fl.velocity[0], fl.velocity[1] - g * t])
    w = fl.angular_velocity
    p, n = np.array(plan.contact_point), np.array(plan.contact_normal)
    tt = np.array([-n[1], n[0]])
    r = p - c
    rp = np.array([-r[1], r[0]])
    (th1, th2), qd = plan.theta, np.array(plan.theta_dot)
    a = float(np.hypot(*(p - P.arm.l1 * np.array([np.cos(th1), np.sin(th1)]))))
    J = hand_contact_jacobian(P.arm, th1, th2, a)
    m_o, s_o = P.object.mass, P.object.inertia
    K = np.eye(2) / m_o + np.outer(rp, rp) / s_o + J @ np.linalg.solve(hand_mass_matrix(P.arm, th1, th2), J.T)
    u = V + w * rp - J @ qd
    B = np.stack([n, tt])
    p_n, p_t = stepped_impact(u @ n, u @ tt, B @ K @ B.T, mu, P.task.restitution)
    assert abs(p_t) > 0.05 * abs(p_n)       # friction matters here: the spin is not the frictionless one
    Pv = p_n * n + p_t * tt
    V2, w2 = V + Pv / m_o, w + (r[0] * Pv[1] - r[1] * Pv[0]) / s_o
    sim = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    # the stepped impact is exact on each straight segment: rounding only (1e-13 measured)
    assert sim.impulse == pytest.approx(p_n, rel=1e-9) and sim.impulse_t == pytest.approx(p_t, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(sim.velocity_after, V2, rtol=1e-9)
    assert sim.angular_velocity_after == pytest.approx(w2, rel=1e-9)
    L = lambda V_, w_: s_o * w_ + m_o * ((c - p)[0] * V_[1] - (c - p)[1] * V_[0])
    assert L(np.array(sim.velocity_after), sim.angular_velocity_after) == pytest.approx(L(V, w), rel=1e-9, abs=1e-12)
    # and the spin change is far from rounding: a flipped sign would miss by 2 |dw|
    assert abs(w2 - w) > 1.0
    assert plan.object_angular_velocity_after == pytest.approx(w2, rel=1e-9)
