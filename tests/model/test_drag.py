"""Drag physics of the simulated world (bat_opt.model.drag): the flight with quadratic air drag,
its RK4 propagation and Jacobian, line crossings and closest approaches, and the drag of the
paper's objects.

Physics is checked against closed forms (the drag-free parabola of bat_opt.model.flight.FreeFlight,
the vertical fall with quadratic drag v(t) = v_T tanh(g t / v_T), its energy balance).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bat_opt.model import drag
from bat_opt.model.flight import FreeFlight as Flight
from bat_opt.problem import load_problem
from bat_opt.model.drag import (Drag, DragFlight, closest_approach_to, cross_vertical, drag_for, flight_derivative,
                                flight_jacobian, propagate, simulate_flight)

from conftest import EXAMPLES

BALL = Drag.sphere(0.02)   # Sec. V: the ping-pong ball, r = 2 cm
BALL_MASS = 0.0027         # Sec. V: 2.7 g
G = 9.81
THROW = (3.2, 0.3, -6.0, 3.0, 0.4, 7.0)  # a hand throw towards the arm: x, y, vx, vy, angle, omega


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
