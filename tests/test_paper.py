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


#: Fig. 7's printed impact inputs, in this order: object centre (0.550, 0.582), velocity
#: (-3.0, -2.91), contact point, contact normal, arm state; and half a unit of each one's last
#: printed digit (the velocity's x has one decimal, 0.05). The angular velocity 10, the mass,
#: the inertia and e = 0.8 are taken as exact (docs/model.md, sec. 8).
FIG7_INPUTS = np.array([0.550, 0.582, -3.0, -2.91, *FIG7_P, *FIG7_N, *FIG7_STATE])
FIG7_HALF = np.array([HALF_UNIT, HALF_UNIT, 0.05, 0.005] + [HALF_UNIT] * 8)
FIG7_OMEGA, FIG7_MASS, FIG7_INERTIA, FIG7_E = 10.0, 0.0175, 0.0000267, 0.8

#: Table I, written out (link 2's and the bat's inertias about J2, docs/model.md, sec. 3)
TABLE_I = dict(l1=0.55, l2=0.35, lb=0.265, d1=0.3426, d2=0.1446, db=0.4423, m1=5.6772, m2=1.0651,
               mb=0.3433, sigma1=0.2929, sigma2=0.0412, sigmab=0.0704)


def _fig7_library(model, X):
    """The library's post-impact (Vx+, Vy+, omega+) and joint rates for inputs X (N, 12), ordered
    as FIG7_INPUTS (bat_opt.model.impact and bat_opt.model.arm)."""
    from bat_opt.model.arm import joint_velocity_after

    ox, oy, Vx, Vy, px, py, nx, ny, th1, th2, t1d, t2d = np.asarray(X, dtype=float).T
    nx, ny = nx / np.hypot(nx, ny), ny / np.hypot(nx, ny)
    w = FIG7_OMEGA
    (c1, s1), (c12, s12) = link_dirs(th1, th2)
    a = c12 * (px - ARM.l1 * c1) + s12 * (py - ARM.l1 * s1)
    rx, ry = px - ox, py - oy
    g1, g2 = contact_jacobian_n(ARM, th1, th2, a, nx, ny)
    vox, voy = contact_point_velocity(Vx, Vy, w, rx, ry)
    v_n = nx * vox + ny * voy - (g1 * t1d + g2 * t2d)
    I = impulse(v_n, nWn_arm(ARM, th1, th2, a, nx, ny, FIG7_MASS, FIG7_INERTIA, rx, ry, model), FIG7_E)
    vx, vy, w2 = object_after(Vx, Vy, w, rx, ry, nx, ny, I, FIG7_MASS, FIG7_INERTIA)
    q1, q2 = joint_velocity_after(ARM, th1, th2, t1d, t2d, a, nx, ny, I)
    return np.column_stack([vx, vy, w2]), np.column_stack([q1, q2])


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _fig7_independent(model, X):
    """(Vx+, Vy+, omega+) and the joint rates after (rigid only; NaN for 'paper') of the
    frictionless impact for inputs X (N, 12), solved here without bat_opt.model.

    rigid: the 6 x 6 linear system in (I, V+, omega+, qdot+): the object's linear and angular
    momentum change by the impulse I n at the contact (m_o dV = I n, sigma_o d omega = (r x n) I),
    the arm's joint-space momentum by -J^T n I (M dqdot = -J^T n I, M of link 1 about J1 and of
    link 2 with the bat as one body about the moving J2, J the Jacobian of the bat point), and the
    restitution of a frictionless impact, v_n+ = -e v_n- (docs/model.md, sec. 5).
    paper: the printed W of Sec. III-C as a matrix, I = -(1 + e) v_n- / n^T W n, then the object's
    momentum balance."""
    A = TABLE_I
    X = np.asarray(X, dtype=float)
    o, V, p, n, th, qd = X[:, 0:2], X[:, 2:4], X[:, 4:6], X[:, 6:8], X[:, 8:10], X[:, 10:12]
    N = len(X)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    w = np.full(N, FIG7_OMEGA)
    m_o, s_o, e = FIG7_MASS, FIG7_INERTIA, FIG7_E
    l1h = np.stack([np.cos(th[:, 0]), np.sin(th[:, 0])], -1)
    l2h = np.stack([np.cos(th[:, 0] + th[:, 1]), np.sin(th[:, 0] + th[:, 1])], -1)
    l1p, l2p = _perp(l1h), _perp(l2h)
    a = np.sum((p - A["l1"] * l1h) * l2h, -1)                    # contact's distance from J2
    J = np.stack([A["l1"] * l1p + a[:, None] * l2p, a[:, None] * l2p], -1)   # columns: d/dtheta_k
    Jn = np.einsum("nij,ni->nj", J, n)                           # J^T n
    r = p - o
    rp = _perp(r)
    r_x_n = r[:, 0] * n[:, 1] - r[:, 1] * n[:, 0]
    v_n = np.sum(n * (V + w[:, None] * rp), -1) - np.sum(Jn * qd, -1)
    assert np.all(v_n < 0)                                       # approaching, (14)
    if model == "paper":
        s2bar = A["sigma2"] + A["m2"] * A["l1"] ** 2
        sbbar = A["sigmab"] + A["mb"] * np.sum((A["l1"] * l1h + A["db"] * l2h) ** 2, -1)
        W = (np.eye(2)[None] / m_o + np.einsum("ni,nj->nij", rp, rp) / s_o
             + A["l1"] / A["sigma1"] * np.einsum("ni,nj->nij", l1p, A["l1"] * l1p + a[:, None] * l2p)
             + (a * a / (s2bar + sbbar))[:, None, None] * np.einsum("ni,nj->nij", l2p, l2p))
        I = -(1.0 + e) * v_n / np.einsum("ni,nij,nj->n", n, W, n)
        obj = np.column_stack([V + I[:, None] * n / m_o, w + r_x_n * I / s_o])
        return obj, np.full((N, 2), np.nan)
    # T = 1/2 sigma1 w1^2 + 1/2 m_2b |v_J2|^2 + h (v_J2 . l2_perp)(w1 + w2) + 1/2 s_2b (w1 + w2)^2,
    # v_J2 = l1 w1 l1_perp, h = m2 d2 + mb db, s_2b = sigma2 + sigmab (both about J2)
    m2b, h, s2b = A["m2"] + A["mb"], A["m2"] * A["d2"] + A["mb"] * A["db"], A["sigma2"] + A["sigmab"]
    cos2 = np.sum(l1p * l2p, -1)
    e1, u = np.array([1.0, 0.0]), np.array([1.0, 1.0])
    M = ((A["sigma1"] + m2b * A["l1"] ** 2) * np.outer(e1, e1)[None]
         + (h * A["l1"] * cos2)[:, None, None] * (np.outer(e1, u) + np.outer(u, e1))[None]
         + s2b * np.outer(u, u)[None])
    K, b = np.zeros((N, 6, 6)), np.zeros((N, 6))
    K[:, 0, 0], K[:, 0, 1], b[:, 0] = -n[:, 0], m_o, m_o * V[:, 0]          # m_o (V+ - V-) = I n
    K[:, 1, 0], K[:, 1, 2], b[:, 1] = -n[:, 1], m_o, m_o * V[:, 1]
    K[:, 2, 0], K[:, 2, 3], b[:, 2] = -r_x_n, s_o, s_o * w                   # sigma_o dw = (r x n) I
    K[:, 3:5, 0], K[:, 3:5, 4:6] = Jn, M                                     # M dq = -J^T n I
    b[:, 3:5] = np.einsum("nij,nj->ni", M, qd)
    K[:, 5, 1], K[:, 5, 2], K[:, 5, 3] = n[:, 0], n[:, 1], np.sum(n * rp, -1)  # v_n+ = -e v_n-
    K[:, 5, 4:6], b[:, 5] = -Jn, -e * v_n
    z = np.linalg.solve(K, b[..., None])[..., 0]
    assert np.all(z[:, 0] > 0)                                   # the bat pushes
    return z[:, 1:4], z[:, 4:6]


def _fig7_box():
    """Every corner of the rounding box of the printed inputs (2^12), then 20000 points inside."""
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=len(FIG7_INPUTS))))
    inside = np.random.default_rng(0).uniform(-1.0, 1.0, (20000, len(FIG7_INPUTS)))
    return FIG7_INPUTS + np.vstack([corners, inside]) * FIG7_HALF


def test_fig7_table_i_is_the_library_arm():
    """Bug caught: a changed default arm (Table I mistyped in bat_opt.model.arm.Arm); and the
    independent solution below, which uses Table I as written out here, solves for the library's
    arm."""
    for k, v in TABLE_I.items():
        assert getattr(ARM, k) == v, k


@pytest.mark.parametrize("model", ["rigid", "paper"])
def test_fig7_impact_solves_the_momentum_equations(model):
    """Bug caught: an error in the impact chain (W, the impulse (8), the velocity jump (1)-(2),
    the joint-rate jump) that the earlier pinned values, taken from the code's own output, would
    only have caught if the pin was re-taken.

    The library's V+ and omega+ (and, rigid, the joint rates after) for Fig. 7's printed state and
    for every rounding of it equal the solution of the momentum and restitution equations solved
    here (_fig7_independent), to 1e-9."""
    X = _fig7_box()
    lib_obj, lib_q = _fig7_library(model, X)
    ind_obj, ind_q = _fig7_independent(model, X)
    np.testing.assert_allclose(lib_obj, ind_obj, rtol=0, atol=1e-9)
    if model == "rigid":
        np.testing.assert_allclose(lib_q, ind_q, rtol=0, atol=1e-9)
    nominal, _ = _fig7_independent(model, FIG7_INPUTS[None])
    got, _ = _fig7_library(model, FIG7_INPUTS[None])
    np.testing.assert_allclose(got, nominal, rtol=0, atol=1e-9)


def _spread(model):
    obj, _ = _fig7_independent(model, _fig7_box())
    return obj.min(axis=0), obj.max(axis=0)


def test_fig7_post_impact_velocity_rigid_model():
    """Fig. 7 prints V+ = (5.493, -1.821). The exact (rigid) impact of the printed digits gives
    (5.549, -1.815), 1 % off (docs/model.md, sec. 8); rounding the printed inputs (half a unit of
    each last digit; the velocity -3.0 has one decimal) spreads V+_x by about +-3 %, and the
    printed V+ lies inside the range the rigid model spans over that rounding (every corner of
    the box and 20000 points inside, solved by _fig7_independent). Replaces the pins (5.549,
    -1.815), which were the code's own output. Bug caught: an impact model whose V+ leaves the
    range the printed figure allows (together with the equality to _fig7_independent above)."""
    v, _ = _fig7_independent("rigid", FIG7_INPUTS[None])
    assert abs(v[0, 0] - 5.493) / 5.493 < 0.015 and abs(v[0, 1] - (-1.821)) < 0.01
    lo, hi = _spread("rigid")
    assert lo[0] <= 5.493 <= hi[0]
    assert lo[1] <= -1.821 <= hi[1]


def test_fig7_post_impact_velocity_paper_model_is_high():
    """The printed decoupled W gives V+_x about 5 % above the printed value (docs/model.md, sec. 8;
    the W forms are in sec. 5), and the printed 5.493 lies below the whole range that rounding
    the printed inputs allows with it: one reason 'rigid' is the default. The range is the box's
    corners (the map is smooth and nearly linear over it; a bounded local minimisation from the
    lowest corner finds nothing lower by more than 1e-6). Replaces the pins (5.746, -1.790), the
    code's own output. Bug caught: the 'paper' W drifting from the printed formula so that it
    would (wrongly) appear to reproduce the printed V+."""
    from scipy.optimize import minimize

    v, _ = _fig7_independent("paper", FIG7_INPUTS[None])
    assert (v[0, 0] - 5.493) / 5.493 == pytest.approx(0.046, abs=0.005)
    lo, hi = _spread("paper")
    start = (_fig7_box()[np.argmin(_fig7_independent("paper", _fig7_box())[0][:, 0])] - FIG7_INPUTS) / FIG7_HALF
    res = minimize(lambda z: _fig7_independent("paper", (FIG7_INPUTS + z * FIG7_HALF)[None])[0][0, 0], start,
                   bounds=[(-1, 1)] * len(FIG7_INPUTS), method="L-BFGS-B")
    assert res.fun >= lo[0] - 1e-6
    assert 5.493 < lo[0] - 0.05          # outside by more than 1 %
    assert lo[1] <= -1.821 <= hi[1]      # (V+_y alone is inside)


def test_fig7_post_impact_angular_velocity():
    """The printed omega+ = 52.455 rad/s is not reproduced: the rigid impact of the printed digits
    gives 59.93 (the printed W 61.08), and r_o x n is only about 9 mm, so each rounding of the
    printed contact point moves omega+ by several percent (docs/model.md, sec. 8). Even so, the
    whole rounding box of the printed inputs spans about 53.6 .. 66.1 rad/s with the rigid model
    (54.6 .. 67.4 with the printed W): the printed 52.455 lies below both, so rounding alone does
    not explain it. Checked here: the library's value against _fig7_independent, and where 52.455
    lies with respect to the rounding spread of either model.
    (The former check was a band 55 < omega+ < 65 around the code's own output.) Bug caught: a
    wrong angular impulse (r_o x n) I / sigma_o, e.g. a sign or a lever arm off by millimetres,
    which the band could not see."""
    v, _ = _fig7_independent("rigid", FIG7_INPUTS[None])
    got, _ = _fig7_library("rigid", FIG7_INPUTS[None])
    assert got[0, 2] == pytest.approx(v[0, 2], abs=1e-9)
    from scipy.optimize import minimize

    for model in ("rigid", "paper"):
        lo, hi = _spread(model)
        assert lo[2] > 52.455 + 1.0 and hi[2] < 70.0, (model, lo[2], hi[2])
        # the corners hold the minimum: a bounded local minimisation from the lowest finds no less
        box = _fig7_box()
        start = (box[np.argmin(_fig7_independent(model, box)[0][:, 2])] - FIG7_INPUTS) / FIG7_HALF
        res = minimize(lambda z: _fig7_independent(model, (FIG7_INPUTS + z * FIG7_HALF)[None])[0][0, 2], start,
                       bounds=[(-1, 1)] * len(FIG7_INPUTS), method="L-BFGS-B")
        assert res.fun >= lo[2] - 1e-6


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
