"""Golden numbers from the paper, each citing its figure and a tolerance the paper supports.

Printed values carry three decimals unless noted; where a number cannot be reproduced to its
printed precision because the paper's own numbers disagree (docs/model.md, sec. 8), the test says
so and checks what the printed inputs do support.
"""

import itertools

import numpy as np
import pytest

from bat_opt import default_problem, resimulate
from bat_opt.model.arm import contact_jacobian_n, energy, inverse_kinematics, link_dirs
from bat_opt.planners.discretised import evaluate
from bat_opt.model.impact import contact_point_velocity, impulse, nWn_arm, object_after
from bat_opt.model.flight import FreeFlight as Flight
from bat_opt.model.swing import timing

from conftest import ARM

HALF_UNIT = 5e-4  # half a unit in the third decimal


# --- Figs. 5-6: the ellipse throw -------------------------------------------------------------

@pytest.mark.parametrize("t, position, rotation", [
    (0.29, (0.688, 0.636), 2.9),   # Fig. 5 caption
    (0.39, (0.408, 0.423), 3.9),   # Sec. IV, Fig. 6
    # (Fig. 5's caption also prints (0.433, 0.881) at t = 0.45, which the stated throw cannot
    # reach; the poses the text gives for t = 0.45 lie on the curves of the stated throw, below.)
])
def test_ellipse_flight_figs_5_6(t, position, rotation):
    """The default problem (g = 9.8) reproduces every printed digit."""
    x, y, _, _, angle, _ = default_problem().flight.at(t)
    assert x == pytest.approx(position[0], abs=HALF_UNIT)
    assert y == pytest.approx(position[1], abs=HALF_UNIT)
    assert angle == pytest.approx(rotation, abs=1e-12)


def test_figs_5_6_were_computed_with_g_9_8():
    """With g = 9.81 the ellipse is at y = 0.42195 at t = 0.39, which prints as 0.422, not the
    paper's 0.423: Figs. 5-6 used 9.8 (docs/model.md, sec. 1)."""
    t = default_problem().flight
    y = Flight(t.position, t.velocity, g=9.81).at(0.39)[1]
    assert abs(y - 0.423) > HALF_UNIT


FIG5_CROSSES = [
    (0.29, (0.559, 0.621), "standard", (1e-3, 1e-3)),   # Fig. 5, the red curve's cross
    (0.45, (-0.178, 2.62), "standard", (1e-3, 1e-2)),   # Fig. 5, c2 (pose P2)
    (0.45, (1.921, -2.62), "mirrored", (1e-3, 1e-2)),   # Fig. 5, c3 (pose P1)
]


def _distance_in_units(theta1, theta2, cross, units):
    """Distance from a printed cross to the nearest pose, in units of the printed last digit."""
    return np.min(np.maximum(np.abs(theta1 - cross[0]) / units[0], np.abs(theta2 - cross[1]) / units[1]))


@pytest.mark.parametrize("t, cross, branch, units", FIG5_CROSSES)
def test_fig5_crosses_lie_on_the_pose_curves(t, cross, branch, units):
    """Each cross lies on the computed curve within one unit of its last printed digit: half a
    unit for rounding the cross, and half a unit because the curve moves by about 1e-3 rad per
    0.5 mm of object position, the rounding of the printed positions. Checked on the contact
    curve (16)-(19), (22)-(23) with the joint ranges, and on the feasible poses that also pass
    the task conditions (13), (14) for the default target."""
    P = default_problem()
    x, y, _, _, phi, _ = P.flight.at(t)
    rx, ry, nx, ny, _ = P.object.shape.contacts(phi, 200_000)
    th1, th2, _, _ = inverse_kinematics(ARM, x + rx, y + ry, nx, ny, *ARM.theta2_limits(branch))
    ok = np.isfinite(th1)
    assert _distance_in_units(th1[ok], th2[ok], cross, units) <= 1.0
    st = evaluate(P.with_settings(samples=100_000), [t], branches=(branch,), velocities=False)
    assert _distance_in_units(st.theta1, st.theta2, cross, units) <= 1.0


@pytest.mark.parametrize("state", [
    (-0.286, 2.182, -0.85, -2.868),   # Fig. 6, optimal (green)
    (-0.184, 2.137, -0.588, -2.450),  # Fig. 6, sub-optimal (red)
])
def test_fig6_printed_states_touch_the_ellipse(state):
    """At t = 0.39 the printed poses put the bat on the ellipse: the gap is within what
    rounding both joint angles to 1e-3 rad allows (half a unit times the lever arms); with
    g = 9.8 it is in fact under 0.1 mm."""
    sim = resimulate(default_problem(), 0.39, state[:2], state[2:])
    lever = ARM.l1 + (ARM.l2 + ARM.lb)  # joint 1 moves the contact by up to this per rad
    assert abs(sim.gap) <= HALF_UNIT * lever + HALF_UNIT * (ARM.l2 + ARM.lb)
    assert ARM.l2 < sim.a <= ARM.l2 + ARM.lb
    assert sim.v_n < 0  # approaching, (14)


def test_fig6_suboptimal_energy_with_the_printed_formula():
    """Fig. 6: the sub-optimal state's printed energy -1.817 is reproduced within 1 % by the
    printed kinetic energies (docs/model.md, sec. 8; the energy models are in sec. 4); the optimal
    state's -3.602 is not reproduced by either model (the printed numbers disagree), so it is not
    tested."""
    E = energy(ARM, -0.184, 2.137, -0.588, -2.450, model="paper")
    assert E == pytest.approx(-1.817, rel=0.01)


def test_rigid_kinetic_energy_from_body_velocities():
    """The exact model is 1/2 qdot^T M qdot: check it against link 1 about J1 plus link 2 and
    bat as one body about the moving J2 (Koenig's theorem with the first moment)."""
    th1, th2, w1, w2 = -0.286, 2.182, -0.85, -2.868
    (c1, s1), (c12, s12) = link_dirs(th1, th2)
    vJ2 = ARM.l1 * w1 * np.array([-s1, c1])
    w = w1 + w2
    m, h, I = ARM.m2 + ARM.mb, ARM.m2 * ARM.d2 + ARM.mb * ARM.db, ARM.sigma2 + ARM.sigmab
    T = 0.5 * ARM.sigma1 * w1**2 + 0.5 * m * vJ2 @ vJ2 + h * w * (vJ2 @ np.array([-s12, c12])) + 0.5 * I * w**2
    U = 9.81 * ((ARM.m1 * ARM.d1 + m * ARM.l1) * s1 + h * s12)
    assert energy(ARM, th1, th2, w1, w2, "rigid") == pytest.approx(T + U, rel=1e-12)


# --- Fig. 7: the polygon ---------------------------------------------------------------------

FIG7_P, FIG7_N = (0.479, 0.564), (0.992, 0.127)
FIG7_STATE = (0.219, 1.479, 0.525, -4.884)


def test_fig7_inverse_kinematics():
    """Fig. 7: contact (0.479, 0.564), normal (0.992, 0.127) -> pose (0.219, 1.479).

    theta1 + theta2, the bat's direction, follows from the normal alone and matches to the printed
    precision. theta1 = alpha + beta with cos beta = n.p / l1 close to 1 (beta ~ 0.1 rad), so
    rounding p and n to 1e-3 moves beta by up to (|dp| + |p| |dn|) / (l1 sin beta): that bound
    is the tolerance on theta1.
    """
    n = np.array(FIG7_N) / np.hypot(*FIG7_N)
    th1, th2, a, _ = inverse_kinematics(ARM, *FIG7_P, *n, *ARM.theta2_limits("standard"))
    th1, th2 = th1[np.isfinite(th1)], th2[np.isfinite(th2)]
    k = np.argmin(np.abs(th1 - FIG7_STATE[0]))
    assert th1[k] + th2[k] == pytest.approx(FIG7_STATE[0] + FIG7_STATE[1], abs=2 * HALF_UNIT)
    beta = np.arccos(n @ FIG7_P / ARM.l1)
    dp = np.hypot(HALF_UNIT, HALF_UNIT)
    bound = (dp + np.hypot(*FIG7_P) * dp) / (ARM.l1 * np.sin(beta))
    assert abs(th1[k] - FIG7_STATE[0]) <= bound + HALF_UNIT


def _fig7_after(model, spread=0.0, n=1, seed=0):
    """Fig. 7's post-impact velocity from its printed state; with spread = 1, over n draws of
    every printed input within its rounding (half a unit of its last digit)."""
    rng = np.random.default_rng(seed)
    u = lambda value, half: value + spread * rng.uniform(-half, half, n)
    ox, oy = u(0.550, HALF_UNIT), u(0.582, HALF_UNIT)
    Vx, Vy = u(-3.0, 0.05), u(-2.91, 0.005)
    px, py = u(FIG7_P[0], HALF_UNIT), u(FIG7_P[1], HALF_UNIT)
    nx, ny = u(FIG7_N[0], HALF_UNIT), u(FIG7_N[1], HALF_UNIT)
    nx, ny = nx / np.hypot(nx, ny), ny / np.hypot(nx, ny)
    th1, th2, t1d, t2d = (u(v, HALF_UNIT) for v in FIG7_STATE)
    w = 10.0
    (c1, s1), (c12, s12) = link_dirs(th1, th2)
    a = c12 * (px - ARM.l1 * c1) + s12 * (py - ARM.l1 * s1)
    rx, ry = px - ox, py - oy
    g1, g2 = contact_jacobian_n(ARM, th1, th2, a, nx, ny)
    vox, voy = contact_point_velocity(Vx, Vy, w, rx, ry)
    v_n = nx * vox + ny * voy - (g1 * t1d + g2 * t2d)
    I = impulse(v_n, nWn_arm(ARM, th1, th2, a, nx, ny, 0.0175, 0.0000267, rx, ry, model), 0.8)
    return object_after(Vx, Vy, w, rx, ry, nx, ny, I, 0.0175, 0.0000267)


def test_fig7_post_impact_velocity_rigid_model():
    """Fig. 7 prints V+ = (5.493, -1.821) from the printed state. From the printed digits the
    exact (rigid) impact gives (5.549, -1.815), 1 % off; rounding the printed inputs (the
    velocity -3.0 has one decimal) spreads V+_x by +-2 %, and the printed V+ lies inside the
    range the rigid model spans over that rounding."""
    vx, vy, _ = _fig7_after("rigid")
    assert vx[0] == pytest.approx(5.549, abs=HALF_UNIT)
    assert vy[0] == pytest.approx(-1.815, abs=HALF_UNIT)
    vx, vy, _ = _fig7_after("rigid", spread=1.0, n=20000)
    assert vx.min() <= 5.493 <= vx.max()
    assert vy.min() <= -1.821 <= vy.max()


def test_fig7_post_impact_velocity_paper_model_is_high():
    """The printed decoupled W gives V+_x about 5 % above the printed value (docs/model.md, sec. 8;
    the W forms are in sec. 5), outside the rounding spread: one reason 'rigid' is the default."""
    vx, vy, _ = _fig7_after("paper")
    assert vx[0] == pytest.approx(5.746, abs=HALF_UNIT)
    assert vy[0] == pytest.approx(-1.790, abs=HALF_UNIT)


def test_fig7_post_impact_angular_velocity():
    """The printed 52.455 rad/s is not reproducible: r_o x n is about 9 mm and each rounding of
    the printed contact point moves it by several percent; either model gives close to 60
    (docs/model.md, sec. 8). Checked here: the rigid model's value and its sign."""
    _, _, w = _fig7_after("rigid")
    assert 55.0 < w[0] < 65.0


def test_fig7_printed_velocity_misses_its_target():
    """Fig. 7's V+ passes about 2 cm from its target (1.5, 0.1), reached 'at time 0.623'."""
    from bat_opt.model.flight import closest_approach

    t, d = closest_approach(0.550, 0.582, 5.493, -1.821, 1.5, 0.1, 9.81)
    assert 0.45 + t == pytest.approx(0.623, abs=0.005)
    assert 0.01 < d < 0.03


# --- Fig. 8: the swing timing ----------------------------------------------------------------

def _timing_box(state, start, tau_max, tau_p):
    """tau, tau1, tau2 over every rounding of the printed state (corners of the box)."""
    out = []
    for d in itertools.product((-HALF_UNIT, HALF_UNIT), repeat=4):
        th1, th2, t1d, t2d = np.add(state, d)
        out.append(timing(th1 - start[0], th2 - start[1], t1d, t2d, *ARM.phi, tau_max - tau_p))
    return np.array(out)


def test_fig8a_pingpong_timing():
    """Fig. 8a: x = (0.038, 2.262, 0.086, -3.276), tau_max = 0.45 -> tau1 = 0.011 (printed).
    It needs tau_p = 0.0025 s: with 0.005 s, (31) has no solution for this state."""
    state, start = (0.038, 2.262, 0.086, -3.276), (0.0, 3.0)
    tau, tau1, tau2 = timing(state[0], state[1] - 3.0, state[2], state[3], *ARM.phi, 0.45 - 0.0025)
    assert tau1 == pytest.approx(0.011, abs=HALF_UNIT)
    assert tau == pytest.approx(0.447, abs=HALF_UNIT)
    # (27) gives tau2 = 0.444 from the printed digits, but tau2 = 2 (tau - r2) is so sensitive
    # to the rounding of the state (dtheta1 = 0.038 is small) that the printed 0.439 lies well
    # inside the range the rounding allows
    box = _timing_box(state, start, 0.45, 0.0025)
    assert tau2 == pytest.approx(0.444, abs=HALF_UNIT)
    assert box[:, 2].min() <= 0.439 <= box[:, 2].max()


def test_fig8b_hexagon_timing():
    """Fig. 8b: x = (-0.052, 2.163, -0.352, -4.769), tau_max = 0.3 -> tau1 = 0.215,
    tau2 = 0.159 (printed), with tau_p = 0.005 s."""
    state = (-0.052, 2.163, -0.352, -4.769)
    tau, tau1, tau2 = timing(state[0], state[1] - 3.0, state[2], state[3], *ARM.phi, 0.3 - 0.005)
    assert tau1 == pytest.approx(0.215, abs=HALF_UNIT)
    assert tau2 == pytest.approx(0.159, abs=HALF_UNIT)


def test_fig8a_needs_the_shorter_latency():
    from bat_opt.model.swing import timing_bounds

    lhs, rhs = timing_bounds(0.038, 2.262 - 3.0, 0.086, -3.276, *ARM.phi, 0.45 - 0.005)
    assert lhs > rhs


def test_fig6_optimal_state():
    """Fig. 6: at t = 0.39 the optimum is x = (-0.286, 2.182, -0.85, ...) and the feasible theta1
    range starts at -0.286. The paper's simulations used no planning latency (the printed
    optimum breaks (31) for any tau_p above 0.4 ms); with tau_p = 0 and dense sampling the planner
    returns the printed pose and rate in either model. theta2_dot and E depend on the target,
    which Figs. 5-6 do not print, so they are not compared (docs/model.md, sec. 8)."""
    from dataclasses import replace

    from bat_opt.planners.discretised import plan

    P = default_problem().with_task(planning_latency=0.0).with_settings(samples=20000)
    for model in ("rigid", "paper"):
        Q = replace(P, model=replace(P.model, impact=model, energy=model))
        r = plan(Q, hit_time=0.39)
        assert r.ok
        assert r.theta[0] == pytest.approx(-0.286, abs=HALF_UNIT)
        assert r.theta[1] == pytest.approx(2.182, abs=HALF_UNIT)
        assert r.theta_dot[0] == pytest.approx(-0.85, abs=0.005)  # printed to two decimals
        st = evaluate(Q, [0.39])
        assert st.theta1[st.feasible].min() == pytest.approx(-0.286, abs=HALF_UNIT)
