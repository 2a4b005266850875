"""The simulated world of issue 5 (bat_opt.world): drag physics, the camera, hand throws, the
arm's actuation noise and the true hit.

Physics is checked against closed forms (the drag-free parabola of bat_opt.objects.Flight, the
vertical fall with quadratic drag v(t) = v_T tanh(g t / v_T), its energy balance) and the hit
against bat_opt.verify.resimulate, which it must reproduce exactly with no noise and no drag.
Statistical tests draw N samples from a fixed seed and allow 4 standard errors.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import bat_opt
from bat_opt.planners import discretised
from bat_opt.model import drag
from bat_opt.sim import world
from bat_opt.model.constants import TARGET_TOL
from bat_opt.model.flight import FreeFlight as Flight
from bat_opt.problem import load_problem
from bat_opt.verify import resimulate
from bat_opt.model.drag import (Drag, DragFlight, closest_approach_to, cross_vertical, drag_for, flight_derivative,
                                flight_jacobian, propagate, simulate_flight)
from bat_opt.sim.world import ActuationNoise, Camera, bat_truth, random_hand_throws

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BALL = Drag.sphere(0.02)   # Sec. V: the ping-pong ball, r = 2 cm
BALL_MASS = 0.0027         # Sec. V: 2.7 g
G = 9.81
THROW = (3.2, 0.3, -6.0, 3.0, 0.4, 7.0)  # a hand throw towards the arm: x, y, vx, vy, angle, omega
SE = 4.0  # allowed standard errors in the statistical tests


@pytest.fixture(scope="module")
def default_plan():
    P = bat_opt.default_problem()
    plan = discretised.plan(P)
    assert plan.ok
    return P, plan


# --- drag and flight -------------------------------------------------------------------------

def test_drag_free_integration_matches_the_paper_flight():
    """solve_ivp without drag reproduces the closed-form parabola, forwards and backwards."""
    fl = Flight(THROW[:2], THROW[2:4], THROW[4], THROW[5], G)
    t = np.linspace(-0.4, 0.9, 27)
    got = simulate_flight(THROW, t, BALL_MASS, None, G)
    np.testing.assert_allclose(got, np.stack(fl.at(t), axis=-1), rtol=0, atol=1e-9)
    # DragFlight with zero drag is the closed form itself
    flat = DragFlight(THROW, BALL_MASS, Drag(0.0, 0.0), G).states(t)
    np.testing.assert_array_equal(flat, np.stack(fl.at(t), axis=-1))


def test_drag_dissipates_energy_monotonically():
    """dE/dt = F . v = -m k |v|^3 < 0: the mechanical energy falls at every step, by exactly the
    work of the drag force (trapezoidal integral of m k |v|^3, fine grid)."""
    t = np.linspace(0.0, 1.0, 2001)
    s = simulate_flight(THROW, t, BALL_MASS, BALL, G)
    v2 = s[:, 2] ** 2 + s[:, 3] ** 2
    E = 0.5 * BALL_MASS * v2 + BALL_MASS * G * s[:, 1]
    assert np.all(np.diff(E) < 0)
    power = BALL_MASS * BALL.k(BALL_MASS) * v2 ** 1.5
    work = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))
    assert E[0] - E[-1] == pytest.approx(work, rel=1e-6)
    # and it travels less far, and ends slower, than the drag-free ball
    free = simulate_flight(THROW, t[-1:], BALL_MASS, None, G)[0]
    assert s[-1, 0] > free[0] and v2[-1] < free[2] ** 2 + free[3] ** 2


def test_terminal_velocity_of_the_ping_pong_ball():
    """A long fall from rest ends at sqrt(2 m g / (rho C_d A)), and on the way follows
    v(t) = v_T tanh(g t / v_T) (the closed form of the vertical fall with quadratic drag)."""
    v_T = math.sqrt(2 * BALL_MASS * G / (BALL.rho * BALL.cd * BALL.area))
    assert BALL.terminal_speed(BALL_MASS, G) == pytest.approx(v_T, rel=1e-12)
    assert 8.0 < v_T < 9.5  # measured ping-pong terminal speeds
    t = np.array([0.25, 0.5, 1.0, 15.0])
    s = simulate_flight((0, 0, 0, 0, 0, 0), t, BALL_MASS, BALL, G)
    np.testing.assert_allclose(-s[:, 3], v_T * np.tanh(G * t / v_T), rtol=1e-8)
    assert -s[-1, 3] == pytest.approx(v_T, rel=1e-8)


def test_rk4_agrees_with_solve_ivp():
    """One RK4 step per camera frame (1/150 s) over 1 s of a ping-pong flight: positions within
    1e-7 m, velocities within 1e-6 m/s of the DOP853 truth; a batch gives the same as singles."""
    dt, n = 1.0 / 150.0, 150
    rk = propagate(np.array(THROW), dt, n, BALL_MASS, BALL, G)
    truth = simulate_flight(THROW, dt * np.arange(n + 1), BALL_MASS, BALL, G)
    assert np.max(np.abs(rk[:, :2] - truth[:, :2])) < 1e-7
    assert np.max(np.abs(rk[:, 2:4] - truth[:, 2:4])) < 1e-6
    np.testing.assert_allclose(rk[:, 4:], truth[:, 4:], atol=1e-9)
    batch = np.array([THROW, (2.0, 1.0, -4.0, 0.0, 0.0, 0.0)])
    rb = propagate(batch, dt, 10, BALL_MASS, BALL, G)
    assert rb.shape == (11, 2, 6)
    np.testing.assert_array_equal(rb[:, 0], propagate(batch[0], dt, 10, BALL_MASS, BALL, G))
    # backwards undoes forwards
    back = propagate(rk[-1], -dt, n, BALL_MASS, BALL, G)[-1]
    np.testing.assert_allclose(back, THROW, atol=1e-7)


def test_flight_jacobian_matches_finite_differences():
    k = BALL.k(BALL_MASS)
    s = np.array(THROW)
    F = flight_jacobian(s, k)
    h = 1e-6
    num = np.column_stack([(flight_derivative(s + h * e, k, G) - flight_derivative(s - h * e, k, G)) / (2 * h)
                           for e in np.eye(6)])
    np.testing.assert_allclose(F, num, atol=1e-7)


def test_vertical_line_crossing_and_closest_approach():
    """The crossing lies on the line and on the trajectory; the closest approach with drag is
    the minimum of a dense sampling; without drag both are the closed forms."""
    x_line = 0.8
    t, s = cross_vertical(THROW, x_line, BALL_MASS, BALL, G)
    assert s[0] == pytest.approx(x_line, abs=1e-10)
    np.testing.assert_allclose(simulate_flight(THROW, [t], BALL_MASS, BALL, G)[0], s, atol=1e-9)
    assert cross_vertical(THROW, 4.0, BALL_MASS, BALL, G) is None  # behind it
    t0, s0 = cross_vertical(THROW, x_line, BALL_MASS, None, G)
    fl = Flight(THROW[:2], THROW[2:4], THROW[4], THROW[5], G)
    assert t0 == pytest.approx((x_line - THROW[0]) / THROW[2], rel=1e-14)
    np.testing.assert_allclose(s0[1:], np.array(fl.at(t0))[1:], atol=1e-12)

    d = (1.0, 0.9)
    tc, dist = closest_approach_to(THROW, d, BALL_MASS, BALL, G)
    ts = np.linspace(0.0, 1.2, 120001)
    xy = simulate_flight(THROW, ts, BALL_MASS, BALL, G)[:, :2]
    dd = np.hypot(xy[:, 0] - d[0], xy[:, 1] - d[1])
    assert dist == pytest.approx(dd.min(), abs=1e-9)
    assert tc == pytest.approx(ts[np.argmin(dd)], abs=2e-5)


def test_drag_for_the_papers_objects():
    """Sphere for the ball; edge-on cork plates for the polygons (thickness from mass)."""
    ping = load_problem(EXAMPLES / "fig8a_pingpong.toml").object
    ball = drag_for(ping.shape, ping.mass)
    assert ball.area == pytest.approx(math.pi * 0.02**2) and ball.cd == drag.SPHERE_CD
    hexagon = load_problem(EXAMPLES / "fig8b_hexagon.toml").object
    d = drag_for(hexagon.shape, hexagon.mass)
    area = 3 * math.sqrt(3) / 2 * 0.052**2       # regular hexagon, R = 52 mm
    thickness = hexagon.mass / (drag.CORK_DENSITY * area)
    assert d.area == pytest.approx(thickness * 6 * 0.052 / math.pi, rel=1e-6)  # mean breadth P / pi
    assert d.k(hexagon.mass) < ball.k(0.0027) / 4  # the heavy hexagon feels far less drag
    with pytest.raises(ValueError, match=r"drag\.cd = -1"):
        Drag(-1.0, 0.01)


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
