"""The simulated world of issue 5 (bat_opt.sim.world): the camera, hand throws, the arm's
actuation noise and the true hit (the drag physics, bat_opt.model.drag, is tested in
tests/model/test_drag.py).

The hit is checked against bat_opt.verify.resimulate, which it must reproduce exactly with no
noise and no drag. Statistical tests draw N samples from a fixed seed and allow 4 standard errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bat_opt
from bat_opt.planners import discretised
from bat_opt.sim import world
from bat_opt.model.constants import TARGET_TOL
from bat_opt.problem import load_problem
from bat_opt.verify import resimulate
from bat_opt.model.drag import DragFlight, closest_approach_to, drag_for, simulate_flight
from bat_opt.sim.world import ActuationNoise, Camera, bat_truth, random_hand_throws

from conftest import EXAMPLES

SE = 4.0  # allowed standard errors in the statistical tests


@pytest.fixture(scope="module")
def default_plan():
    P = bat_opt.default_problem()
    plan = discretised.plan(P)
    assert plan.ok
    return P, plan


# --- camera ----------------------------------------------------------------------------------

def test_camera_noise_statistics():
    cam = Camera(sigma_position=0.002, sigma_angle=0.03, wrap_angle=False)
    N = 20000
    fl = DragFlight((0.5, 0.4, 0.0, 0.0, 0.3, 0.0), 1.0, None, 0.0)   # at rest, no gravity
    f = cam.observe(fl, np.arange(N) / cam.rate, np.random.default_rng(3))
    err = f[:, 1:] - np.array([0.5, 0.4, 0.3])
    sig = np.array([0.002, 0.002, 0.03])
    assert np.all(np.abs(err.mean(axis=0)) < SE * sig / math.sqrt(N))
    assert np.all(np.abs(err.std(axis=0) / sig - 1) < SE / math.sqrt(2 * N))
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < SE / math.sqrt(N)
    np.testing.assert_allclose(np.diff(f[:, 0]), 1 / 150, rtol=1e-9)


def test_camera_is_reproducible_drops_frames_and_wraps_angles():
    hand = random_hand_throws(0, 1, load_problem(EXAMPLES / "fig8b_hexagon.toml"))[0]
    fl = hand.flight()
    cam = Camera(drop_probability=0.3)
    a = cam.frames(fl, 0.0, 0.6, np.random.default_rng(11))
    b = cam.frames(fl, 0.0, 0.6, np.random.default_rng(11))
    np.testing.assert_array_equal(a, b)
    assert len(a) == 91 and a[-1, 0] == pytest.approx(0.6)   # 0.6 s at 150 fps, both ends
    dropped = np.isnan(a[:, 1])
    assert np.all(np.isnan(a[dropped, 1:])) and np.all(np.isfinite(a[:, 0]))
    assert np.all(np.isfinite(a[~dropped, 1:]))
    big = Camera(drop_probability=0.3).observe(fl, np.linspace(0, 0.6, 20000), np.random.default_rng(1))
    frac = np.isnan(big[:, 1]).mean()
    assert abs(frac - 0.3) < SE * math.sqrt(0.3 * 0.7 / 20000)
    ok = ~dropped
    assert np.all((a[ok, 3] >= -np.pi) & (a[ok, 3] < np.pi))
    # with zero noise the camera returns the truth (angle wrapped)
    exact = Camera(sigma_position=0.0, sigma_angle=0.0).frames(fl, 0.0, 0.6, np.random.default_rng(2))
    x, y, _, _, ang, _ = fl.at(exact[:, 0])
    np.testing.assert_array_equal(exact[:, 1], x)
    np.testing.assert_allclose(np.angle(np.exp(1j * (exact[:, 3] - ang))), 0.0, atol=1e-12)


# --- hand throws -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["fig8a_pingpong", "fig8b_hexagon", "fig7_polygon", None])
def test_hand_throws_are_reproducible_and_pass_through_reach(name):
    P = load_problem(EXAMPLES / f"{name}.toml") if name else bat_opt.default_problem()
    throws = random_hand_throws(7, 6, P)
    again = random_hand_throws(np.random.default_rng(7), 6, P)
    assert throws == again
    assert random_hand_throws(8, 6, P) != throws
    sp = world.ThrowSpread()
    for h in throws:
        assert sp.launch_x[0] <= h.position[0] <= sp.launch_x[1]    # "more than 3 m away"
        assert sp.speed[0] <= h.speed <= sp.speed[1]
        assert sp.elevation[0] <= h.elevation <= sp.elevation[1]
        # with drag it passes exactly through its point, which is inside the bat's reach
        x, y = h.flight().states(h.t_through)[:2]
        assert math.hypot(x - h.through[0], y - h.through[1]) < 1e-8
        _, d = closest_approach_to(h.state0, (0.0, 0.0), h.mass, h.drag, h.g)
        assert d <= P.arm.reach - sp.reach_margin + 1e-9


# --- actuation -------------------------------------------------------------------------------

def test_actuation_noise_statistics():
    noise = ActuationNoise()
    np.testing.assert_allclose(noise.sigma_theta, (0.0013, 0.008))        # Sec. V bounds / 2
    np.testing.assert_allclose(noise.sigma_theta_dot, (0.006, 0.0325))
    assert ActuationNoise.from_bounds(sigmas=1.0).sigma_theta == (0.0026, 0.016)
    rng = np.random.default_rng(5)
    N = 20000
    draws = np.array([np.concatenate(noise.apply((0.1, 2.0), (-0.5, -4.0), rng)) for _ in range(N)])
    err = draws - np.array([0.1, 2.0, -0.5, -4.0])
    sig = np.array([*noise.sigma_theta, *noise.sigma_theta_dot])
    assert np.all(np.abs(err.mean(axis=0)) < SE * sig / math.sqrt(N))
    assert np.all(np.abs(err.std(axis=0) / sig - 1) < SE / math.sqrt(2 * N))
    # independent errors: every pair of the four uncorrelated (a rate error drawn from its angle's
    # normal would make them perfectly correlated)
    r = np.corrcoef(err.T)
    assert np.all(np.abs(r[np.triu_indices(4, 1)]) < SE / math.sqrt(N))
    a = noise.apply((0.1, 2.0), (-0.5, -4.0), np.random.default_rng(9))
    assert a == noise.apply((0.1, 2.0), (-0.5, -4.0), np.random.default_rng(9))
    assert ActuationNoise.none().apply((0.1, 2.0), (-0.5, -4.0), rng) == ((0.1, 2.0), (-0.5, -4.0))


# --- the hit ---------------------------------------------------------------------------------

def test_bat_truth_reproduces_resimulate_without_noise_or_drag(default_plan):
    P, plan = default_plan
    state = P.flight.at(plan.t_hit)
    out = bat_truth(P, state, plan.theta, plan.theta_dot)
    ref = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    assert out.touched and out.reason == "" and out.contact_time == 0.0
    assert out.sim == ref                                   # the same impact, bit for bit
    assert out.state_after[2:4] == ref.velocity_after
    assert out.state_after[5] == ref.angular_velocity_after
    assert out.target_error == ref.target_error
    assert out.closest_time == ref.flight_time
    assert out.line_error < TARGET_TOL
    static = bat_truth(P, state, plan.theta, plan.theta_dot, contact="static")
    assert static.sim == ref and static.target_error == ref.target_error


def test_a_mistimed_hit_sweeps_into_the_object(default_plan):
    """The object 3 ms late: the sweeping bat meets it later, at another pose, and still sends it
    near the target; the static test says the boundary is beyond the bat's half-thickness."""
    P, plan = default_plan
    late = P.flight.at(plan.t_hit - 0.003)
    out = bat_truth(P, late, plan.theta, plan.theta_dot)
    assert out.touched and 0.0 < out.contact_time < 0.003
    assert out.theta[1] == pytest.approx(plan.theta[1] + plan.theta_dot[1] * out.contact_time)
    assert abs(out.sim.gap) < 1e-9 and P.arm.l2 < out.sim.a <= P.arm.l2 + P.arm.lb
    assert out.target_error < 0.05
    static = bat_truth(P, late, plan.theta, plan.theta_dot, contact="static")
    assert not static.touched and "half-thickness" in static.reason and static.target_error == math.inf
    # an object far from the bat is not touched
    far = np.array(P.flight.at(plan.t_hit)) + np.array([0.0, 0.5, 0, 0, 0, 0])
    miss = bat_truth(P, far, plan.theta, plan.theta_dot)
    assert not miss.touched and miss.reason and miss.line_error == math.inf


def test_bat_truth_with_drag_flies_the_ball_with_drag():
    """Fig. 8a's plan (drag-free) with the true ball flight after the hit: the ball falls short
    of the drag-free path, and the reported crossing is on the dragged trajectory."""
    P = load_problem(EXAMPLES / "fig8a_pingpong.toml")
    plan = discretised.plan(P)
    assert plan.ok
    state = P.flight.at(plan.t_hit)
    free = bat_truth(P, state, plan.theta, plan.theta_dot)
    dragged = bat_truth(P, state, plan.theta, plan.theta_dot, drag=drag_for(P.object.shape, P.object.mass))
    assert free.target_error < TARGET_TOL
    assert dragged.touched and dragged.sim == free.sim   # same impact: drag acts only in flight
    assert dragged.line_height < P.task.target[1] - 0.01
    s = simulate_flight(dragged.state_after, [dragged.line_time], P.object.mass, drag_for(P.object.shape, P.object.mass),
                        P.model.gravity)[0]
    assert s[0] == pytest.approx(P.task.target[0], abs=1e-9)
    assert s[1] == pytest.approx(dragged.line_height, abs=1e-9)


def _hand_hit(P, state, theta, theta_dot):
    """The frictionless rigid impact and the drag-free flight after it, by hand: (V+, omega+,
    closest approach to the target [m]).

    Contact: the bat line through J2 = l1 (cos theta1, sin theta1) along u = (cos, sin)(theta1 +
    theta2), its normal n towards the object's centre, the object's boundary point extreme along
    -n (its support point). The bat's velocity there is J theta_dot with J's columns the point's
    velocity under a unit rate of each joint, perp(p - J1) and perp(p - J2) (a rotation about
    the joint). The arm's mass matrix from its bodies: link 1's sigma_1 about J1; link 2 and the
    bat one body about J2 (mass m2 + mb, first moment m2 d2 + mb db, inertia sigma2 + sigmab), so
    M11 = sigma1 + m_2b l1^2 + 2 h l1 cos theta2 + s_2b, M12 = s_2b + h l1 cos theta2, M22 = s_2b.
    The impulse P n makes the normal contact velocity -e times what it was: P = -(1 + e) v_n /
    (1/m + (r x n)^2 / sigma_o + n^T J M^-1 J^T n). The flight after it is the parabola; its
    closest approach to d solves the cubic d/dt |p(t) - d|^2 = 0."""
    x, y, Vx, Vy, phi, w = (float(v) for v in state)
    arm, m, sig = P.arm, P.object.mass, P.object.inertia
    th1, th2 = theta
    perp = lambda v: np.array([-v[1], v[0]])
    J2 = arm.l1 * np.array([math.cos(th1), math.sin(th1)])
    u = np.array([math.cos(th1 + th2), math.sin(th1 + th2)])
    n = perp(u) * np.sign(perp(u) @ (np.array([x, y]) - J2))
    r = np.array([float(v) for v in P.object.shape.support(phi, *n)])
    p = np.array([x, y]) + r
    J = np.column_stack([perp(p), perp(p - J2)])
    h, m2b, s2b = arm.m2 * arm.d2 + arm.mb * arm.db, arm.m2 + arm.mb, arm.sigma2 + arm.sigmab
    c = math.cos(th2)
    Mm = np.array([[arm.sigma1 + m2b * arm.l1 ** 2 + 2 * h * arm.l1 * c + s2b, s2b + h * arm.l1 * c],
                   [s2b + h * arm.l1 * c, s2b]])
    v_n = n @ (np.array([Vx, Vy]) + w * perp(r) - J @ np.asarray(theta_dot))
    rxn = r[0] * n[1] - r[1] * n[0]
    Pn = -(1.0 + P.task.restitution) * v_n / (1.0 / m + rxn ** 2 / sig + n @ J @ np.linalg.solve(Mm, J.T @ n))
    V = np.array([Vx, Vy]) + Pn * n / m
    w2 = w + rxn * Pn / sig
    q = np.array([x, y]) - np.asarray(P.task.target, float)
    G = np.array([0.0, -P.model.gravity])
    roots = np.roots([0.5 * G @ G, 1.5 * V @ G, V @ V + q @ G, q @ V])
    ts = [0.0] + [t.real for t in roots if abs(t.imag) < 1e-9 and t.real > 0]
    err = min(float(np.linalg.norm(q + V * t + 0.5 * G * t * t)) for t in ts)
    return V, w2, err


@pytest.mark.parametrize("name", ["default", "fig8b_hexagon", "fig7_polygon"])
def test_bat_truth_is_the_impact_worked_by_hand(name):
    """bat_truth at the plan's hit, and with the joint rates off by (0.05, -0.08) rad/s (the same
    contact, another impulse), against :func:`_hand_hit`: the object's velocity and spin after the
    impact to 1e-12 relative (the same equations, other arithmetic), the closest approach to the
    target to 1e-9 m (bat_truth's is a bracketed minimisation). The ellipse, the hexagon and the
    Fig. 7 polygon: contact offsets off the normal, so the spin term matters. Bug caught: an
    impact or a contact Jacobian wrong in the code both bat_truth and resimulate call (a
    comparison of the two cannot see it): a J1 lever dropped from the Jacobian, the object's
    inertia term or the restitution's 1 + e wrong, the normal's side flipped."""
    P = bat_opt.default_problem() if name == "default" else load_problem(EXAMPLES / f"{name}.toml")
    plan = discretised.plan(P)
    assert plan.ok and P.model.impact == "rigid" and P.task.friction == 0.0
    state = P.flight.at(plan.t_hit)
    for rates in (plan.theta_dot, (plan.theta_dot[0] + 0.05, plan.theta_dot[1] - 0.08)):
        out = bat_truth(P, state, plan.theta, rates)
        assert out.touched and out.contact_time == 0.0
        V, w2, err = _hand_hit(P, state, plan.theta, rates)
        np.testing.assert_allclose(out.state_after[2:4], V, rtol=1e-12, atol=0)
        assert out.state_after[5] == pytest.approx(w2, rel=1e-12)
        assert out.target_error == pytest.approx(err, abs=1e-9)
    assert err > 1e-3          # the rate error moved the object off the target: the check is not vacuous


def test_hand_throws_spread_as_the_throw_spread_says():
    """150 throws around the Fig. 7 polygon (spin 10 rad/s): the through-points uniform over the
    disc of radius 0.15 m about the nominal hit point (the mean of r^2 / R^2 is 1/2 for a uniform
    disc, 1/3 if r itself were uniform; within 4 standard errors, sqrt(1/12 / N)), and the spins
    uniform in 10 +- 3 rad/s (every one inside, the mean within 4 standard errors, the variance
    3^2 / 3 within 4 of its relative standard errors, sqrt((9/5 - 1) / N) for a uniform). Bug caught: through-points crowded at the
    centre (r uniform instead of sqrt), the spin drawn about 0 instead of the problem's, a spread
    of the wrong width."""
    P = load_problem(EXAMPLES / "fig7_polygon.toml")
    N, sp = 150, world.ThrowSpread()
    throws = random_hand_throws(3, N, P)
    hx, hy = world.nominal_hit_point(P)
    r2 = np.array([((h.through[0] - hx) ** 2 + (h.through[1] - hy) ** 2) / sp.through_radius ** 2 for h in throws])
    assert np.all(r2 <= 1.0 + 1e-12)
    assert abs(r2.mean() - 0.5) < SE * math.sqrt(1 / 12 / N)
    w0 = float(P.flight.at(0.0)[5])
    assert w0 == 10.0
    dw = np.array([h.angular_velocity - w0 for h in throws])
    assert np.all(np.abs(dw) <= sp.spin)
    assert abs(dw.mean()) < SE * sp.spin / math.sqrt(3 * N)
    assert abs(dw.var() / (sp.spin ** 2 / 3) - 1) < SE * math.sqrt(0.8 / N)


def test_a_mistimed_hit_is_the_impact_worked_by_hand_at_the_contact(default_plan):
    """The object 3 ms late (as above): at the contact time bat_truth reports, the object is
    where its flight puts it then and the arm where its constant rates do; the hit there, worked by
    hand (:func:`_hand_hit`), gives the velocities after it, the position they start from (the
    contact's, not the commanded time's) and the target error. Bug caught: the flight after a
    mistimed hit started from the object's state at the commanded time (a 1 cm jump here), the
    arm's pose at the contact not advanced by its rates."""
    P, plan = default_plan
    late = P.flight.at(plan.t_hit - 0.003)
    out = bat_truth(P, late, plan.theta, plan.theta_dot)
    assert out.touched and 0.0 < out.contact_time < 0.003
    dt = out.contact_time
    state = np.array([float(v) for v in P.flight.at(plan.t_hit - 0.003 + dt)])
    th = (plan.theta[0] + plan.theta_dot[0] * dt, plan.theta[1] + plan.theta_dot[1] * dt)
    np.testing.assert_allclose(out.theta, th, rtol=0, atol=1e-12)
    V, w2, err = _hand_hit(P, state, th, plan.theta_dot)
    np.testing.assert_allclose(out.state_after[:2], state[:2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.state_after[2:4], V, rtol=1e-7, atol=0)
    assert out.state_after[5] == pytest.approx(w2, rel=1e-7)
    assert out.target_error == pytest.approx(err, abs=1e-6)
    assert math.hypot(*(state[:2] - np.array(late[:2]))) > 0.005


def test_a_touch_beyond_the_bat_s_tip_at_the_commanded_time_is_no_hit(default_plan):
    """The object placed so that at the commanded time its boundary touches the bat's line
    exactly (gap 0) 5 cm beyond the tip (a = l2 + lb + 0.05): that is not a contact on the bat
    (18), and the sweep around it finds none either, so the hit misses, saying so. Bug caught: a
    contact at the commanded time accepted without the on-bat check (the object batted by air
    beyond the tip)."""
    P, plan = default_plan
    th1, th2 = plan.theta
    J2 = P.arm.l1 * np.array([math.cos(th1), math.sin(th1)])
    u = np.array([math.cos(th1 + th2), math.sin(th1 + th2)])
    s0 = np.array([float(v) for v in P.flight.at(plan.t_hit)])
    n = np.array([-u[1], u[0]])
    n = n * np.sign(n @ (s0[:2] - J2))
    r = np.array([float(v) for v in P.object.shape.support(s0[4], *n)])
    s0[:2] = J2 + (P.arm.l2 + P.arm.lb + 0.05) * u - r
    out = bat_truth(P, s0, plan.theta, plan.theta_dot)
    assert not out.touched and "off the bat" in out.reason, out.reason
    static = bat_truth(P, s0, plan.theta, plan.theta_dot, contact="static")
    assert not static.touched and "off the bat" in static.reason


def test_frame_times_include_an_end_that_falls_on_a_frame():
    """For every end k / 150 s (k = 1 .. 400, each computed in floating point, some of them a hair
    below k frames when multiplied back by the rate) the camera gives k + 1 frames from 0 to that
    end, the last at it. Bug caught: frame_times counting floor(t_end * rate) without the guard,
    which loses the last frame wherever k / 150 * 150 rounds below k."""
    cam = Camera()
    below = [k for k in range(1, 401) if k / 150.0 * 150.0 < k]
    assert below                             # the guard is needed for some ends
    for k in range(1, 401):
        t = cam.frame_times(0.0, k / 150.0)
        assert len(t) == k + 1 and t[-1] == pytest.approx(k / 150.0, abs=1e-12), k


def test_a_mistimed_hit_with_drag_starts_from_where_the_dragged_flight_is_at_the_contact():
    """Fig. 8a's ball 3 ms late with drag: the object's position at the contact bat_truth reports
    is the dragged flight's from the late state over the contact time (DragFlight, solve_ivp at
    rtol 1e-10; the sweep's one RK4 step from its grid leaves ~1e-12 m), and the velocities after
    the impact are the hand-worked impact's there. Bug caught: the sweep's contact state stepped
    from its grid node by the wrong interval (with drag only: a drag-free flight is closed form)."""
    P = load_problem(EXAMPLES / "fig8a_pingpong.toml")
    plan = discretised.plan(P)
    drag = drag_for(P.object.shape, P.object.mass)
    late = tuple(float(v) for v in P.flight.at(plan.t_hit - 0.003))
    out = bat_truth(P, late, plan.theta, plan.theta_dot, drag=drag)
    assert out.touched and 0.0 < out.contact_time < 0.003
    at = DragFlight(late, P.object.mass, drag, P.model.gravity).states(out.contact_time)
    np.testing.assert_allclose(out.state_after[:2], at[:2], rtol=0, atol=1e-9)
    th = tuple(plan.theta[i] + plan.theta_dot[i] * out.contact_time for i in range(2))
    V, w2, _ = _hand_hit(P, at, th, plan.theta_dot)
    np.testing.assert_allclose(out.state_after[2:4], V, rtol=1e-6, atol=0)


def test_a_bat_that_reaches_the_object_but_does_not_push_it_is_no_hit(default_plan):
    """At the plan's hit the object touches the bat (gap 0) but moves away from it 1 m/s faster
    than the bat's contact point along the normal: v_n > 0, the impulse (8) is 0, and that is no
    hit ("does not push"). Bug caught: a zero impulse taken for a hit (the object flies on
    untouched and is reported batted)."""
    P, plan = default_plan
    s = np.array([float(v) for v in P.flight.at(plan.t_hit)])
    ref = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    assert ref.v_n < 0 and abs(ref.gap) < 1e-9
    # v_n = n . (v_o + omega x r - v_b): moving the object's velocity by (1 - v_n) n makes it +1 m/s
    s[2:4] -= (ref.v_n - 1.0) * np.array(ref.contact_normal)
    out = bat_truth(P, s, plan.theta, plan.theta_dot)
    assert not out.touched and "does not push" in out.reason, out.reason


def test_hand_throws_at_the_edge_of_reach_keep_their_through_points_inside_it():
    """The default problem hit at 0.26 s, where its throw is 1.03 m from J1: the disc of through-
    points (0.15 m) reaches past the limit reach - margin = 1.065 m, yet all 40 throws pass through
    points inside it, and their flights come no further than it from J1. Bug caught: the reach
    test on the through-point dropped (throws the arm cannot reach, planned as misses; the
    examples' hit points lie too deep inside the reach for the disc to cross it)."""
    P = bat_opt.default_problem().with_task(hit_time=0.26)
    sp = world.ThrowSpread()
    limit = P.arm.reach - sp.reach_margin
    hx, hy = world.nominal_hit_point(P)
    assert math.hypot(hx, hy) + sp.through_radius > limit + 0.1
    for h in random_hand_throws(5, 40, P):
        assert math.hypot(*h.through) <= limit
        _, d = closest_approach_to(h.state0, (0.0, 0.0), h.mass, h.drag, h.g)
        assert d <= limit + 1e-9
