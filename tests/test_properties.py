"""Property tests (hypothesis, derandomized) of the physics and geometry of bat_opt.

Each test derives what it checks from first principles (Newton's laws, the two-link Lagrangian,
plane geometry) or from an independent method (numpy.roots, dense sampling, re-simulation),
never from the function under test. Tolerances come from bat_opt.model.constants where they are
the package's own promises (TARGET_TOL, CONSTRAINT_TOL, CONTACT_TOL, SAME_CONTACT_TOL); the
others are floating-point round-off allowances, stated where used.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import bat_opt
from bat_opt.planners import discretised
from bat_opt.model.backend import cubic_roots, quadratic_roots
from bat_opt.model.arm import (Arm, bat_point, contact_jacobian_n, energy, eta_c, ik_residuals,
                         inverse_kinematics, mass_matrix)
from bat_opt.model.constants import (CONSTRAINT_TOL, CONTACT_TOL, DEGENERATE_LEAD, GRAVITY,
                               SAME_CONTACT_TOL, TARGET_TOL)
from bat_opt.model.impact import impulse, nWn_arm, nWn_free, object_after, task_coefficients, task_roots
from bat_opt.model.swing import lambdas, timing_bounds, velocity_set
from bat_opt.verify import check_plan, resimulate

from conftest import ARM


def prop(n):
    return settings(derandomize=True, deadline=None, max_examples=n,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def fl(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


unit_angle = fl(-np.pi, np.pi)


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def perp(v):
    return np.array([-v[1], v[0]])


# ==== Sec. II: free-bat frictionless impact with energetic restitution ======================

@prop(300)
@given(m_o=fl(0.005, 1.0), m_b=fl(0.05, 3.0), s_o=fl(1e-6, 1e-2), s_b=fl(1e-4, 0.1),
       ro=st.tuples(fl(-0.1, 0.1), fl(-0.1, 0.1)), rb=st.tuples(fl(-0.4, 0.4), fl(-0.4, 0.4)),
       alpha=unit_angle, Vo=st.tuples(fl(-8, 8), fl(-8, 8)), Vb=st.tuples(fl(-8, 8), fl(-8, 8)),
       wo=fl(-30, 30), wb=fl(-20, 20), e=fl(0.0, 1.0))
def test_free_bat_impact_conserves_momenta_and_loses_restitution_energy(
        m_o, m_b, s_o, s_b, ro, rb, alpha, Vo, Vb, wo, wb, e):
    """Sec. II, W of (4), (6), (8), (1): impulse I n on the object, -I n on the bat, at p."""
    n = np.array([np.cos(alpha), np.sin(alpha)])
    ro, rb, Vo, Vb = map(np.asarray, (ro, rb, Vo, Vb))
    vo = Vo + wo * perp(ro)
    vb = Vb + wb * perp(rb)
    v_n = float(n @ (vo - vb))
    assume(v_n < -1e-3)  # approaching: an impact happens
    nWn = nWn_free(n[0], n[1], m_o, s_o, ro[0], ro[1], m_b, s_b, rb[0], rb[1])
    # (4) built as a matrix, by hand
    W = (m_o + m_b) / (m_o * m_b) * np.eye(2) + np.outer(perp(ro), perp(ro)) / s_o \
        + np.outer(perp(rb), perp(rb)) / s_b
    assert nWn == pytest.approx(n @ W @ n, rel=1e-12)
    I = impulse(v_n, nWn, e)
    assert I >= 0
    Vox, Voy, wo2 = object_after(Vo[0], Vo[1], wo, ro[0], ro[1], n[0], n[1], I, m_o, s_o)
    Vo2 = np.array([Vox, Voy])
    # the bat's response, (1), written out here: -I n at r_b
    Vb2 = Vb - I * n / m_b
    wb2 = wb - cross(rb, I * n) / s_b
    scale_p = m_o * np.abs(Vo).max() + m_b * np.abs(Vb).max() + I + 1e-9
    # total linear momentum of bat + object
    P0, P1 = m_o * Vo + m_b * Vb, m_o * Vo2 + m_b * Vb2
    assert np.allclose(P0, P1, rtol=0, atol=1e-12 * scale_p)
    # angular momentum of each body about the contact point p (the impulse passes through p):
    # L_p = sigma w + m (c - p) x V, with c - p = -r
    for (m, s, r, V, w, V2, w2) in ((m_o, s_o, ro, Vo, wo, Vo2, wo2), (m_b, s_b, rb, Vb, wb, Vb2, wb2)):
        L0 = s * w + m * cross(-r, V)
        L1 = s * w2 + m * cross(-r, V2)
        assert L1 == pytest.approx(L0, rel=1e-9, abs=1e-12 * (abs(s * w) + m * np.abs(V).max() + I))
    # kinetic energy lost = (1 - e^2) E_max, E_max of (6)
    T = lambda Vo_, wo_, Vb_, wb_: 0.5 * (m_o * Vo_ @ Vo_ + s_o * wo_**2 + m_b * Vb_ @ Vb_ + s_b * wb_**2)
    T0, T1 = T(Vo, wo, Vb, wb), T(Vo2, wo2, Vb2, wb2)
    E_max = v_n**2 / (2.0 * nWn)
    assert T0 - T1 == pytest.approx((1.0 - e * e) * E_max, rel=1e-7, abs=1e-10 * T0)
    # frictionless: the normal contact velocity is linear in I with slope n^T W n, so energetic
    # restitution coincides with Newton's law v_n+ = -e v_n- (central or not); the tangential
    # contact velocity is NOT preserved in general (W n has a tangential part when r_perp is not
    # along n), so that is not asserted.
    v_n2 = float(n @ ((Vo2 + wo2 * perp(ro)) - (Vb2 + wb2 * perp(rb))))
    assert v_n2 == pytest.approx(-e * v_n, rel=1e-9, abs=1e-12)


# ==== Sec. III-C: impact with the bat held by the arm ("rigid" model) =========================

def hand_mass_matrix(arm: Arm, th1, th2):
    """Two-link mass matrix from the bodies' own velocities (no lumping, no formula reuse).

    Link 1 pivots about J1 (sigma1 about J1). Link 2 and the bat rotate at th1_dot + th2_dot;
    their centres are at l1 l1_hat + d l2_hat; sigma2, sigmab are about J2 (docs/model.md, sec. 3),
    so about their centres they are sigma - m d^2.
    """
    l1h = np.array([np.cos(th1), np.sin(th1)])
    l2h = np.array([np.cos(th1 + th2), np.sin(th1 + th2)])
    M = np.zeros((2, 2))
    M[0, 0] += arm.sigma1
    for m, d, s in ((arm.m2, arm.d2, arm.sigma2), (arm.mb, arm.db, arm.sigmab)):
        Jc = np.column_stack([arm.l1 * perp(l1h) + d * perp(l2h), d * perp(l2h)])
        Jw = np.array([[1.0, 1.0]])
        M += m * Jc.T @ Jc + (s - m * d * d) * Jw.T @ Jw
    return M


def hand_contact_jacobian(arm: Arm, th1, th2, a):
    l1h = np.array([np.cos(th1), np.sin(th1)])
    l2h = np.array([np.cos(th1 + th2), np.sin(th1 + th2)])
    return np.column_stack([arm.l1 * perp(l1h) + a * perp(l2h), a * perp(l2h)])


@prop(300)
@given(th1=fl(-0.429, 3.571), th2=fl(-3.1, 3.1), qd=st.tuples(fl(-1, 1), fl(-5, 5)),
       a=fl(0.3501, 0.615), face=st.sampled_from([1.0, -1.0]),
       ro_ang=unit_angle, ro_len=fl(0.0, 0.08), Vo=st.tuples(fl(-6, 6), fl(-6, 6)), wo=fl(-20, 20),
       m_o=fl(0.002, 0.2), s_o=fl(1e-6, 1e-3), e=fl(0.0, 1.0))
def test_arm_impact_rigid_model_from_joint_space_impulse(th1, th2, qd, a, face, ro_ang, ro_len, Vo, wo,
                                                         m_o, s_o, e):
    """M dq = J^T (-I n): the arm's effective inverse mass along n is n^T J M^-1 J^T n, and the
    impact loses (1 - e^2) E_max of the arm's and the object's kinetic energy."""
    M = hand_mass_matrix(ARM, th1, th2)
    M11, M12, M22 = mass_matrix(ARM, th2, "rigid")
    assert np.allclose([M11, M12, M22], [M[0, 0], M[0, 1], M[1, 1]], rtol=1e-12, atol=1e-14)
    J = hand_contact_jacobian(ARM, th1, th2, a)
    # the bat's contact point moves with J qd: compare with a finite difference of bat_point
    h = 1e-7
    for k in range(2):
        dq = np.zeros(2); dq[k] = h
        p1 = np.array(bat_point(ARM, th1 + dq[0], th2 + dq[1], a))
        p0 = np.array(bat_point(ARM, th1 - dq[0], th2 - dq[1], a))
        assert np.allclose((p1 - p0) / (2 * h), J[:, k], atol=1e-6)
    l2h = np.array([np.cos(th1 + th2), np.sin(th1 + th2)])
    n = face * perp(l2h)          # either face of the bat
    g = np.array(contact_jacobian_n(ARM, th1, th2, a, n[0], n[1]))
    assert np.allclose(g, J.T @ n, atol=1e-14)
    ro = ro_len * np.array([np.cos(ro_ang), np.sin(ro_ang)])
    Vo, qd = np.asarray(Vo), np.asarray(qd)
    v_n = float(n @ (Vo + wo * perp(ro) - J @ qd))
    assume(v_n < -1e-3)
    Minv_JT = np.linalg.solve(M, J.T)
    nWn_hand = 1.0 / m_o + cross(ro, n) ** 2 / s_o + n @ J @ Minv_JT @ n
    nWn = nWn_arm(ARM, th1, th2, a, n[0], n[1], m_o, s_o, ro[0], ro[1], "rigid")
    assert nWn == pytest.approx(nWn_hand, rel=1e-10)
    I = impulse(v_n, nWn, e)
    Vx2, Vy2, wo2 = object_after(Vo[0], Vo[1], wo, ro[0], ro[1], n[0], n[1], I, m_o, s_o)
    Vo2 = np.array([Vx2, Vy2])
    qd2 = qd + np.linalg.solve(M, J.T @ (-I * n))       # M dq = J^T (-I n)
    T = lambda V, w, q: 0.5 * (m_o * V @ V + s_o * w * w + q @ M @ q)
    T0, T1 = T(Vo, wo, qd), T(Vo2, wo2, qd2)
    E_max = v_n**2 / (2.0 * nWn_hand)
    assert T0 - T1 == pytest.approx((1.0 - e * e) * E_max, rel=1e-7, abs=1e-10 * T0)
    v_n2 = float(n @ (Vo2 + wo2 * perp(ro) - J @ qd2))
    assert v_n2 == pytest.approx(-e * v_n, rel=1e-8, abs=1e-12)


@prop(200)
@given(th1=fl(-0.429, 3.571), th2=fl(-3.1, 3.1), a=fl(0.3501, 0.615), face=st.sampled_from([1.0, -1.0]),
       ro=st.tuples(fl(-0.08, 0.08), fl(-0.08, 0.08)), qd=st.tuples(fl(-1, 1), fl(-5, 5)))
def test_paper_models_match_the_printed_formulas(th1, th2, a, face, ro, qd):
    """The 'paper' n^T W n is the printed W of Sec. III-C, and the 'paper' mass matrix is the
    printed T_1 + T_2 + T_b of Sec. III-E (both built here from the printed text)."""
    A = ARM
    l1h = np.array([np.cos(th1), np.sin(th1)])
    l2h = np.array([np.cos(th1 + th2), np.sin(th1 + th2)])
    n = face * perp(l2h)
    ro = np.asarray(ro)
    m_o, s_o = 0.0175, 3.55e-5
    s2bar = A.sigma2 + A.m2 * A.l1**2
    sbbar = A.sigmab + A.mb * np.sum((A.l1 * l1h + A.db * l2h) ** 2)
    W = (np.eye(2) / m_o + np.outer(perp(ro), perp(ro)) / s_o
         + A.l1 / A.sigma1 * np.outer(perp(l1h), A.l1 * perp(l1h) + a * perp(l2h))
         + a * a / (s2bar + sbbar) * np.outer(perp(l2h), perp(l2h)))
    got = nWn_arm(A, th1, th2, a, n[0], n[1], m_o, s_o, ro[0], ro[1], "paper")
    assert got == pytest.approx(n @ W @ n, rel=1e-12)
    t1d, t2d = qd
    T = 0.5 * A.sigma1 * t1d**2
    for m, d, s in ((A.m2, A.d2, A.sigma2), (A.mb, A.db, A.sigmab)):
        T += 0.5 * s * t2d**2 + 0.5 * m * A.l1**2 * t1d**2 + m * d * A.l1 * np.cos(th2) * (t1d**2 + t1d * t2d)
    U = GRAVITY * (A.m1 * A.d1 * np.sin(th1) + (A.m2 + A.mb) * A.l1 * np.sin(th1)
                   + (A.m2 * A.d2 + A.mb * A.db) * np.sin(th1 + th2))
    assert energy(A, th1, th2, t1d, t2d, "paper") == pytest.approx(T + U, rel=1e-12, abs=1e-12)
    # and the exact model: 1/2 qd^T M qd with the hand-built M
    q = np.array(qd)
    assert energy(A, th1, th2, t1d, t2d, "rigid") == pytest.approx(
        0.5 * q @ hand_mass_matrix(A, th1, th2) @ q + U, rel=1e-12, abs=1e-12)


def _hand_energy(model, th1, th2, t1d, t2d):
    """E = T + U [J] written from the bodies: "rigid" 1/2 qd^T M qd with the hand-built M,
    "paper" the printed T_1 + T_2 + T_b of Sec. III-E (as in the test above)."""
    A = ARM
    U = GRAVITY * (A.m1 * A.d1 * np.sin(th1) + (A.m2 + A.mb) * A.l1 * np.sin(th1)
                   + (A.m2 * A.d2 + A.mb * A.db) * np.sin(th1 + th2))
    if model == "rigid":
        q = np.array([t1d, t2d])
        return 0.5 * q @ hand_mass_matrix(A, th1, th2) @ q + U
    T = 0.5 * A.sigma1 * t1d**2
    for m, d, s in ((A.m2, A.d2, A.sigma2), (A.mb, A.db, A.sigmab)):
        T += 0.5 * s * t2d**2 + 0.5 * m * A.l1**2 * t1d**2 + m * d * A.l1 * np.cos(th2) * (t1d**2 + t1d * t2d)
    return T + U


@prop(300)
@given(th1=fl(-0.429, 3.571), th2=fl(-3.1, 3.1), lam1=fl(-8, 8), lam2=st.one_of(fl(-6, 6), st.just(0.0)),
       model=st.sampled_from(["rigid", "paper"]))
def test_eta_c_is_the_stationary_point_of_the_energy_along_the_line(th1, th2, lam1, lam2, model):
    """Bug caught: eta_c with a dropped or mis-signed term (lam2 M12, the lam1 factor, M22 for
    M11), or of the other energy model. (It was checked before only by values pinned from older
    commits.) E along the line theta2_dot = lam1 + lam2 theta1_dot is a quadratic in theta1_dot
    (U does not depend on the rates), so its stationary point is the vertex of the parabola
    through three samples f(-1), f(0), f(1): x* = (f(-1) - f(1)) / (2 (f(-1) - 2 f(0) + f(1))),
    with f from the hand-built energies (_hand_energy), exact up to round-off."""
    f = [_hand_energy(model, th1, th2, x, lam1 + lam2 * x) for x in (-1.0, 0.0, 1.0)]
    curv = f[0] - 2.0 * f[1] + f[2]          # u^T M u [kg m^2]: > 0.29 for "rigid", any sign for "paper"
    assume(abs(curv) > 1e-2)
    want = (f[0] - f[2]) / (2.0 * curv)
    # round-off: the f are sums of terms up to ~50 J, so each difference carries ~1e-14 J, and
    # x* ~ 1e-14 / |curv| absolute per unit of |x*| + 1
    assert eta_c(ARM, th2, lam1, lam2, model) == pytest.approx(want, rel=1e-9, abs=1e-9)


# ==== (12)-(14): the task quadratic ==========================================================

@prop(300)
@given(q=st.tuples(fl(0.3, 3.0), fl(-1.5, 1.5)), alpha=fl(-1.5, 1.5), V=st.tuples(fl(-6, 0), fl(-4, 4)))
def test_task_roots_send_the_object_through_the_target(q, alpha, V):
    """Every root c of (12) (V+ = V- + c n) flies the centre through d = o + q at t = q_x / V_x+;
    (13) is the discriminant of this expansion (the printed (13), with q x n in the second term,
    is refuted below on an explicit case)."""
    qx, qy = q
    nx, ny = np.cos(alpha), np.sin(alpha)
    Vx, Vy = V
    c, tf, disc_ok = task_roots(qx, qy, nx, ny, Vx, Vy, GRAVITY)
    A, B, C = task_coefficients(qx, qy, nx, ny, Vx, Vy, GRAVITY)
    disc = B * B - 4 * A * C
    if abs(disc) > 1e-9 * (B * B + abs(4 * A * C)) and abs(A) > 1e-9:
        assert bool(disc_ok) == (disc >= 0)
    for ci, ti in zip(c, tf):
        if not np.isfinite(ci) or not (ti > 1e-6) or abs(ci) > 1e6:
            continue
        Vx2, Vy2 = Vx + ci * nx, Vy + ci * ny
        x = Vx2 * ti
        y = Vy2 * ti - 0.5 * GRAVITY * ti * ti
        assert np.hypot(x - qx, y - qy) <= 1e-9 * (1 + abs(ci) + np.hypot(Vx, Vy)) * (1 + ti * ti)


def test_printed_condition_13_has_a_sign_error():
    """Explicit case where the printed (13) and the correct discriminant disagree: the printed
    form says a root exists, yet (12) has no real root (checked by brute force over c)."""
    qx, qy, nx, ny, Vx, Vy = 1.0, 1.0, 1.0, 0.0, -3.0, 0.0
    nq = nx * qy - ny * qx
    Vq = Vx * qy - Vy * qx
    printed = (nx * Vq + Vx * nq) ** 2 - 4 * nx * (-nq) * (0.5 * GRAVITY * qx**2 + Vx * Vq)
    A, B, C = task_coefficients(qx, qy, nx, ny, Vx, Vy, GRAVITY)
    assert printed >= 0 and B * B - 4 * A * C < 0
    cs = np.linspace(-100, 100, 200001)
    Vx2, Vy2 = Vx + cs * nx, Vy + cs * ny
    lhs12 = qy * Vx2**2 - Vx2 * Vy2 * qx + 0.5 * GRAVITY * qx**2
    assert np.all(lhs12 > 0)   # (12) has no root: the printed condition is wrong here


# ==== (15)-(21): FK(IK(p)) = p ===============================================================

def _ik_check(px, py, nx, ny, branch, tally):
    """The checks of the IK on one contact; ``tally`` counts the configurations whose residuals were
    checked and the completeness cases that were decided (inside / outside every range)."""
    lo2, hi2 = ARM.theta2_limits(branch)
    th1, th2, a, _ = inverse_kinematics(ARM, px, py, nx, ny, lo2, hi2)
    lo1, hi1 = ARM.theta1_range
    for k in range(2):
        if not np.isfinite(th1[k]):
            continue
        tally["residuals"] += 1
        r16, r17, ak = ik_residuals(ARM, th1[k], th2[k], px, py, nx, ny)
        assert abs(r16) <= 1e-12 and abs(r17) <= 1e-12
        assert ak == pytest.approx(a[k], abs=1e-12)
        assert ARM.l2 < ak <= ARM.l2 + ARM.lb
        assert lo1 <= th1[k] <= hi1 and lo2 <= th2[k] <= hi2
        # the bat line passes through p with normal +-n
        bx, by = bat_point(ARM, th1[k], th2[k], ak)
        assert np.hypot(bx - px, by - py) <= 1e-12
    # completeness: an independent solution of (20)-(21) inside every range (away from its edges)
    # must be returned; one clearly outside must not
    beta = np.arccos(np.clip((nx * px + ny * py) / ARM.l1, -1, 1))
    for k, sgn in enumerate((1.0, -1.0)):
        t1 = np.arctan2(ny, nx) + sgn * beta
        l1h = np.array([np.cos(t1), np.sin(t1)])
        phi2 = np.arctan2(nx * l1h[0] + ny * l1h[1], nx * l1h[1] - ny * l1h[0])  # (21) without pi
        cands = []
        for t2 in (phi2, phi2 + np.pi):
            l2h = np.array([np.cos(t1 + t2), np.sin(t1 + t2)])
            ak = l2h @ (np.array([px, py]) - ARM.l1 * l1h)
            if ak > 0:
                cands.append((t2, ak))
        if not cands:
            continue
        t2, ak = cands[0]
        t1w = lo1 + np.mod(t1 - lo1, 2 * np.pi)
        t2w = lo2 + np.mod(t2 - lo2, 2 * np.pi)
        m = 1e-9
        inside = (t1w < hi1 - m and t1w > lo1 + m and t2w < hi2 - m and t2w > lo2 + m
                  and ARM.l2 + m < ak < ARM.l2 + ARM.lb - m)
        outside = (t1w > hi1 + m or t2w > hi2 + m or ak < ARM.l2 - m or ak > ARM.l2 + ARM.lb + m)
        if inside:
            tally["inside"] += 1
            assert np.isfinite(th1[k]) and th1[k] == pytest.approx(t1w, abs=1e-9)
            assert th2[k] == pytest.approx(t2w, abs=1e-9)
        if outside:
            tally["outside"] += 1
            assert np.isnan(th1[k])
    return th1, th2, a


def test_ik_configurations_touch_the_contact():
    """Bug caught: an IK pose that misses its contact ((16), (17) or (18) off), leaves its ranges,
    or a configuration that exists and is not returned (a wrong wrap of theta1 or theta2, the
    (21) angle off by pi). The contacts are built from poses (theta1 in Theta_1, theta2 in the
    branch's Theta_2, a on the bat, either face; 2 mrad and 1 mm inside the edges), so every
    example has a configuration to check: the constructed pose must be one of the two returned,
    and both returned poses are checked against forward kinematics and against an independent
    solution of (20)-(21). (Contacts drawn uniformly over the disc had reached the residual
    checks on 12 % of examples.) The fraction that reaches each check is asserted."""
    tally = {"examples": 0, "residuals": 0, "inside": 0, "outside": 0}

    @prop(300)
    @given(u1=fl(0.0, 1.0), u2=fl(0.0, 1.0), ua=fl(0.0, 1.0), face=st.sampled_from([1.0, -1.0]),
           branch=st.sampled_from(["standard", "mirrored"]))
    def one(u1, u2, ua, face, branch):
        (lo1, hi1), (lo2, hi2) = ARM.theta1_range, ARM.theta2_limits(branch)
        m = 2e-3
        t1 = lo1 + m + u1 * (hi1 - lo1 - 2 * m)
        t2 = lo2 + m + u2 * (hi2 - lo2 - 2 * m)
        a = ARM.l2 + 1e-3 + ua * (ARM.lb - 2e-3)
        l2h = np.array([np.cos(t1 + t2), np.sin(t1 + t2)])
        p = ARM.l1 * np.array([np.cos(t1), np.sin(t1)]) + a * l2h
        n = face * np.array([-l2h[1], l2h[0]])
        tally["examples"] += 1
        th1, th2, aa = _ik_check(p[0], p[1], n[0], n[1], branch, tally)
        found = [k for k in range(2) if np.isfinite(th1[k]) and abs(th1[k] - t1) <= 1e-9]
        assert found, (t1, t2, a, th1)
        assert th2[found[0]] == pytest.approx(t2, abs=1e-9) and aa[found[0]] == pytest.approx(a, abs=1e-12)

    one()
    n = tally["examples"]
    assert n >= 250
    assert tally["residuals"] >= n and tally["inside"] >= 0.9 * n and tally["outside"] >= 0.2 * n, tally


# ==== (26)-(31): the exact set of theta1_dot ==================================================

def _brute_margin(x, dt1, dt2, lam1, lam2, T, eps=(0.0, 0.0), n_tau=1000):
    """Brute force of (26), (27), (29), (30), Omega written from the paper's inequalities, not from
    (31) or bat_opt.model.swing. For theta1_dot = x (theta2_dot = lam1 + lam2 x) and each tau1 of
    the grid T k / n_tau, k = 1..n_tau, on (0, T]: tau = dtheta1 / theta1_dot + tau1 / 2 and
    tau2 = 2 (tau - dtheta2 / theta2_dot) (eq. (27) for both joints), and the inequalities
    tau2 > 0, tau > tau1, tau > tau2, tau <= T (30) and |theta_k_dot| + eps_k Phi_k <= Phi_k tau_k
    (29; eps_k = Phi_k / j_k for the jerk-limited model, 0 for the paper's), each written as a
    margin in seconds (>= 0 when it holds; (29) divided by Phi_k). Returns (m, h): m the largest
    over the grid of the smallest margin (-inf where (26) or Omega fails: |theta_k_dot| <=
    Omega_k, theta_k_dot dtheta_k > 0), h = T / n_tau the grid step.

    m > 0: some grid tau1 satisfies everything, a witness: x is feasible. Every margin moves by at
    most h (tau2, tau - tau1, tau - tau2, tau, tau_k) when tau1 moves by one step, and some grid
    point is within h of any tau1 in (0, T]: so m < -h means no tau1 at all, x is infeasible.
    Between the two lies what the grid cannot resolve."""
    (w1, w2), (d1, d2) = ARM.omega, ARM.phi
    x = np.atleast_1d(np.asarray(x, dtype=float))
    y = lam1 + lam2 * x
    tau1 = T * np.arange(1, n_tau + 1) / n_tau
    m = np.full(len(x), -np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        signs = (x * dt1 > 0) & (y * dt2 > 0) & (np.abs(x) <= w1) & (np.abs(y) <= w2)
        idx = np.flatnonzero(signs)
        for i in range(0, len(idx), 256):
            j = idx[i:i + 256]
            xs, ys = x[j, None], y[j, None]
            tau = dt1 / xs + 0.5 * tau1
            tau2 = 2.0 * (tau - dt2 / ys)
            g = np.minimum(np.minimum(tau2, tau - tau1), np.minimum(tau - tau2, T - tau))
            g = np.minimum(g, tau1 - (np.abs(xs) / d1 + eps[0]))
            g = np.minimum(g, tau2 - (np.abs(ys) / d2 + eps[1]))
            m[j] = np.max(np.where(np.isnan(g), -np.inf, g), axis=1)
    return m, T / n_tau


#: distances from the set's breakpoints at which it is sampled [rad/s]
OFFSETS = np.geomspace(1e-5, 1e-2, 7)


def _set_vs_dense(dt1, dt2, lam1, lam2, T, eps=(0.0, 0.0), n=201, near=1e-6, extra=()):
    """velocity_set against the brute force :func:`_brute_margin` at n grid values of theta1_dot over
    [-Omega_1, Omega_1], the midpoint of every piece velocity_set returns (so that a narrow piece
    is sampled too), values 1e-5 .. 1e-2 either side of each breakpoint (where a misplaced boundary
    shows) and ``extra``, farther than ``near`` from every breakpoint of the pieces (the
    paper's strict inequalities are checked non-strict there). A value in the set must not be
    one the brute force proves infeasible (margin < -h); a value it proves feasible (margin > 0)
    must be in the set; values in between are what the tau1 grid cannot resolve and are not
    compared."""
    w1 = ARM.omega[0]
    lo, hi, ok = velocity_set(ARM, dt1, dt2, lam1, lam2, T, eps)
    mids = 0.5 * (lo + hi)
    bps = np.unique(np.concatenate([lo, hi]))
    # either side of every breakpoint, from 1e-5 to 1e-2 rad/s away: a misplaced boundary of the
    # set shows there
    offsets = np.concatenate([-OFFSETS, OFFSETS])
    near_bps = (bps[:, None] + offsets[None, :]).ravel()
    x = np.concatenate([np.linspace(-w1, w1, n), mids, near_bps, np.asarray(extra, dtype=float)])
    x = x[np.abs(x) <= w1]
    inset = np.zeros(len(x), dtype=bool)
    for a, b, o in zip(lo, hi, ok):
        if o:
            inset |= (x >= a) & (x <= b)
    far = np.min(np.abs(x[:, None] - bps[None, :]), axis=1) > near
    m, h = _brute_margin(x, dt1, dt2, lam1, lam2, T, eps)
    strict, loose = m > 0, m >= -h
    bad = np.flatnonzero(far & ((inset & ~loose) | (strict & ~inset)))
    unresolved = int(np.sum(far & loose & ~strict & ~inset)) + int(np.sum(far & inset & ~strict))
    return bad, x, np.where(inset, loose, strict), lo, hi, ok, (int(far.sum()), unresolved)


def test_velocity_set_brute_force_resolves_almost_every_value():
    """Bug caught: a brute force (below) too coarse to decide, which would make the velocity-set
    tests vacuous. Guard for the two tests around it: the values the tau1 grid cannot resolve (not compared)
    are a small share of those compared, on 200 seeded draws of the same family, so the brute
    force decides almost every comparison."""
    rng = np.random.default_rng(7)
    compared = unresolved = 0
    for _ in range(200):
        lam2 = [rng.uniform(-6, 6), 0.0, rng.choice([-1, 1]) * 10.0 ** -rng.uniform(6, 10)][rng.integers(3)]
        *_, (c, u) = _set_vs_dense(rng.uniform(-1.5, 1.5), rng.uniform(-4, 4), rng.uniform(-8, 8), lam2,
                                   rng.uniform(0.02, 0.8), EPS[rng.integers(2)])
        compared, unresolved = compared + c, unresolved + u
    assert compared > 30000 and unresolved <= 0.01 * compared, (compared, unresolved)


def _describe(bad, x, truth):
    return f"{len(bad)} grid points disagree, e.g. theta1_dot = {x[bad[:3]]} (truth {truth[bad[:3]]})"


# lam2 = -g1 / g2 vanishes where the contact is the foot of the perpendicular from J1 to the bat
# line (a = -l1 cos theta2, reached for theta2 near 2.3 .. pi): cover it log-uniformly
def signed(lo, hi):
    return st.tuples(st.sampled_from([1.0, -1.0]), fl(lo, hi)).map(lambda t: t[0] * t[1])


tiny = signed(6, 10).map(lambda v: float(np.copysign(10.0 ** -abs(v), v)))   # +-1e-10 .. 1e-6
small_or_any = st.one_of(fl(-6, 6), tiny, st.just(0.0))


#: (eps_1, eps_2) of the paper's (29) and of the jerk-limited one with the default jerk limits
EPS = [(0.0, 0.0), tuple(d / j for d, j in zip(ARM.phi, ARM.jerk))]

uniform_cases = st.tuples(fl(-1.5, 1.5), fl(-4, 4), fl(-8, 8), small_or_any, fl(0.02, 0.8))


@st.composite
def cross_cases(draw):
    """Cases where the cross terms of (31) decide: with r_k = dtheta_k / theta_k_dot at a state
    (x0, y0), r2 / r1 in [0.3, 0.8] puts |theta1_dot| / delta1 <= 4 r2 - 2 r1 near its edge and
    r2 / r1 in [1.3, 2.6] puts |theta2_dot| / delta2 + 2 r2 <= 4 r1 there (uniform draws of
    dtheta_k rarely do: the single-joint bounds are closed forms, the cross terms are not)."""
    x0, y0 = draw(signed(0.01, 0.84)), draw(signed(0.01, 4.95))
    r1 = draw(fl(0.005, 0.4))
    r2 = r1 * draw(st.one_of(fl(0.3, 0.8), fl(1.3, 2.6)))
    lam2 = draw(small_or_any)
    T = max(r1, r2) + draw(fl(0.0, 0.3))
    return x0 * r1, y0 * r2, y0 - lam2 * x0, lam2, T


@prop(300)
@given(case=st.one_of(uniform_cases, cross_cases()), eps=st.sampled_from(EPS))
def test_velocity_set_matches_dense_sampling(case, eps):
    """Bug caught: an error in (31) as bat_opt.model.swing writes it (timing_terms /
    timing_bounds, which velocity_set itself calls, so a reference built on them shares it: e.g.
    the max of (31)'s left side taken as a min, or one of its terms dropped), in the cubics of
    the cross terms, or in the jerk-limited eps terms: the set against a brute force over tau1
    written from the paper's inequalities (_brute_margin)."""
    dt1, dt2, lam1, lam2, T = case
    bad, x, truth, *_ = _set_vs_dense(dt1, dt2, lam1, lam2, T, eps)
    assert len(bad) == 0, _describe(bad, x, truth)


@prop(300)
@given(x0=signed(1e-3, 0.84), y0=signed(1e-3, 4.95), f1=fl(0.05, 0.95), f2=fl(0.05, 0.95),
       extra=fl(0.01, 0.3), slack=fl(0.0, 0.2), lam2=small_or_any)
def test_velocity_set_contains_a_constructed_feasible_state(x0, y0, f1, f2, extra, slack, lam2):
    """Build a swing that satisfies (26)-(30) with margin, derive dtheta_k from (27), and check the
    set holds its theta1_dot and agrees with the brute force of the paper's inequalities
    (_brute_margin; formerly with timing_bounds, which velocity_set calls). Bug caught: a set
    that loses feasible states near the edges of (31) or misplaces its boundaries there."""
    d1, d2 = ARM.phi
    t1 = abs(x0) / d1 / f1              # (29) with margin: tau_k delta_k > |theta_k_dot|
    t2 = abs(y0) / d2 / f2
    tau = max(t1, t2) + extra            # tau > tau_k
    T = tau + slack                      # (30)
    dt1, dt2 = x0 * (tau - t1 / 2), y0 * (tau - t2 / 2)   # (27), so (26) holds
    lam1 = y0 - lam2 * x0
    bad, x, truth, lo, hi, ok, _ = _set_vs_dense(dt1, dt2, lam1, lam2, T, extra=[x0])
    assert len(bad) == 0, _describe(bad, x, truth)
    inside = np.any(ok & (lo <= x0) & (x0 <= hi))
    near_bp = np.min(np.abs(np.concatenate([lo, hi]) - x0)) <= 1e-6
    assert inside or near_bp


# ==== real roots against numpy.roots =========================================================

def _np_real_roots(coeffs):
    r = np.roots(coeffs)
    return r, np.sort(r[np.abs(r.imag) <= 1e-9 * np.maximum(1.0, np.abs(r))].real)


def _roots_agree(got, coeffs, deg):
    """Every real root numpy finds is found (and nothing else), unless numpy's roots are so close
    together (or so nearly real) that which are real is ill-conditioned."""
    allr, want = _np_real_roots(coeffs)
    if len(allr) >= 2:
        mag = np.maximum(1.0, np.maximum(np.abs(allr)[:, None], np.abs(allr)[None, :]))
        d = np.abs(allr[:, None] - allr[None, :]) / mag + np.eye(len(allr))
        if np.min(d) < 1e-4:
            return  # near-multiple roots: the count of real roots is ill-conditioned
    if np.any((np.abs(allr.imag) > 1e-9 * np.maximum(1, np.abs(allr))) & (np.abs(allr.imag) < 1e-4 * np.maximum(1, np.abs(allr)))):
        return
    got = np.sort(got[np.isfinite(got)])
    assert len(got) == len(want), f"coefficients {coeffs}: got {got}, numpy {want}"
    assert np.allclose(got, want, rtol=1e-7, atol=1e-7), f"coefficients {coeffs}: got {got}, numpy {want}"


coef = fl(-10, 10)
lead_scale = st.one_of(st.just(1.0), st.floats(-11, 0).map(lambda e: 10.0**e))


def _reference(coeffs):
    """numpy.roots after dropping leading coefficients the code documents as degenerate
    (|lead| <= DEGENERATE_LEAD times the largest coefficient, applied degree by degree)."""
    coeffs = list(coeffs)
    while len(coeffs) > 1 and abs(coeffs[0]) <= DEGENERATE_LEAD * max(map(abs, coeffs)):
        coeffs = coeffs[1:]
    return coeffs


@prop(500)
@given(a=coef, b=coef, c=coef, d=coef, s=lead_scale)
def test_cubic_roots_against_numpy(a, b, c, d, s):
    a = a * s
    assume(max(abs(a), abs(b), abs(c), abs(d)) > 1e-3)
    got = cubic_roots(a, b, c, d)
    assert got.shape == (3,)
    ref = _reference([a, b, c, d])
    assume(len(ref) >= 2)
    _roots_agree(got, ref, len(ref) - 1)


@prop(500)
@given(a=coef, b=coef, c=coef, s=lead_scale)
def test_quadratic_roots_against_numpy(a, b, c, s):
    a = a * s
    assume(max(abs(a), abs(b), abs(c)) > 1e-3)
    got = quadratic_roots(a, b, c)
    assert got.shape == (2,)
    ref = _reference([a, b, c])
    assume(len(ref) >= 2)
    _roots_agree(got, ref, len(ref) - 1)


# ==== the discretised planner on random throws ==============================================

from bat_opt.analysis.random_problems import build_throw as _build


def build_throw(hx, hy_frac, t_hit, *args):
    """The library's generator (bat_opt.analysis.random_problems), with the hit point it was built
    from."""
    hy = hy_frac * float(np.sqrt(0.8**2 - hx**2))
    return _build(hx, hy_frac, t_hit, *args), (hx, hy), t_hit


SHAPES = ["ellipse", "circle", "polygon"]
MODELS = ["rigid", "paper"]


@st.composite
def throws(draw):
    """Hit point within 0.8 m of J1 with x in [0.1, 0.7], t_hit in [0.25, 0.6], incoming velocity
    vx in [-5, -2], vy in [-2, 3]; target x in [1, 3], y in [-0.5, 1.5]; three shapes."""
    return build_throw(
        draw(fl(0.1, 0.7)), draw(fl(-1, 1)), draw(fl(0.25, 0.6)), draw(fl(-5, -2)), draw(fl(-2, 3)),
        draw(st.sampled_from(SHAPES)), draw(fl(0.03, 0.08)), draw(fl(0.03, 0.08)),
        draw(fl(0, 2 * np.pi)), draw(fl(-15, 15)), draw(fl(1, 3)), draw(fl(-0.5, 1.5)),
        draw(fl(0.3, 1.0)), draw(st.sampled_from(MODELS)), draw(st.sampled_from(MODELS)))


def seeded_throws(n, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.uniform
    for _ in range(n):
        yield build_throw(u(0.1, 0.7), u(-1, 1), u(0.25, 0.6), u(-5, -2), u(-2, 3),
                          SHAPES[rng.integers(3)], u(0.03, 0.08), u(0.03, 0.08), u(0, 2 * np.pi),
                          u(-15, 15), u(1, 3), u(-0.5, 1.5), u(0.3, 1.0),
                          MODELS[rng.integers(2)], MODELS[rng.integers(2)])


@prop(150)
@given(throws())
def test_reach_interval_contains_the_hit_time(thrown):
    """The object is within 0.8 m of J1 at t_hit, so it is inside the bat's reach then."""
    P, (hx, hy), t_hit = thrown
    x, y = P.flight.at(t_hit)[:2]
    assert np.hypot(x - hx, y - hy) < 1e-9       # the generator itself
    window = P.reach_window()
    assert window is not None, f"reach_window is None for {P.flight}"
    assert window[0] <= t_hit <= window[1]


def _joint_time_fraction(D, tau, delta, omega, lam, f=0.9, top=0.9):
    """u = tau_k / tau for a joint that moves D = |dtheta_k| > 0 in a swing of tau [s] by the
    profile of (27), theta_k_dot = dtheta_k / (tau (1 - u / 2)), with margins: (29) with a factor
    f, |theta_k_dot| <= f delta tau_k, i.e. D <= f delta tau^2 u (1 - u / 2); Omega with f,
    u <= 2 (1 - D / (f omega tau)); and tau_k <= top tau. ``lam`` in [0, 1] picks u between the
    smallest and the largest such u. None if no u qualifies."""
    k = D / (f * delta * tau * tau)                      # u (1 - u/2) >= k
    if k >= top * (1 - top / 2):
        return None
    u_lo = 1.0 - np.sqrt(1.0 - 2.0 * k)
    u_hi = min(top, 2.0 * (1.0 - D / (f * omega * tau)))
    if not u_lo < u_hi:
        return None
    return u_lo + lam * (u_hi - u_lo)


@st.composite
def constructed_hits(draw):
    """A problem built backwards from a hit state that Algorithm 1 can find, so that (almost)
    every example has a plan.

    At a hit time t_hit on the scan's grid (0.005 s steps), the object (ellipse, circle or the
    hexagon of bat_opt.analysis.random_problems, at a drawn angle) touches the bat at one of the
    planner's own contact samples (the sampling of problem.planner at that angle), on the bat
    with 3 cm to spare at either end; the arm's pose is the one whose bat line has that normal,
    and its rates follow the profile of (27) from the start pose (0, 3) with margins in every
    swing constraint: tau <= 0.95 (t_hit - tau_p), tau_k <= 0.9 tau, |theta_k_dot| <= 0.9 Phi_k tau_k
    and <= 0.9 Omega_k (29), (30). The object approaches the bat (v_n <= -0.3 m/s); the target is
    put on the re-simulated outgoing flight, 1.3-3 m from J1, so the hit state solves (12) with
    c > 0 (14). Constructions that cannot meet all this are rejected (assume)."""
    A, g = ARM, 9.81
    (d1, d2), (w1, w2) = A.phi, A.omega
    tau_p = 0.005
    t_hit = 0.005 * draw(st.integers(60, 110))                 # 0.30 .. 0.55 s
    T = t_hit - tau_p
    tau = T * draw(fl(0.7, 0.95))
    # joint 1: a displacement it can make in tau
    u1_lam = draw(fl(0.2, 0.8))
    D1_max = min(0.9 * d1 * tau * tau * 0.45, 0.9 * w1 * tau * 0.55)   # at u = 0.9 either bound
    dtheta1 = draw(signed(0.05, 0.95)) * D1_max
    u1 = _joint_time_fraction(abs(dtheta1), tau, d1, w1, u1_lam)
    assume(u1 is not None)
    theta1 = dtheta1                                            # start pose theta1 = 0
    # the object and its contact: one of the planner's samples
    shape = draw(st.sampled_from(SHAPES))
    size1, size2 = draw(fl(0.03, 0.08)), draw(fl(0.03, 0.08))
    obj = {"shape": shape, "mass": 0.0175}
    if shape == "ellipse":
        obj.update(semi_axes=[size1, size2], inertia=0.0175 * (size1**2 + size2**2) / 4)
    elif shape == "circle":
        obj.update(radius=0.75 * size1, inertia=0.0175 * (0.75 * size1) ** 2 / 2)
    else:
        from bat_opt.analysis.random_problems import HEXAGON
        obj.update(vertices=HEXAGON, inertia=3.01e-5)
    phi = draw(fl(0.0, 2 * np.pi))
    spec = bat_opt.problem_from_dict({"object": obj, "throw": {"position": [2.0, 1.0], "velocity": [-3.0, 0.0]},
                                      "task": {"target": [3.0, 0.0]}})
    rx, ry, nx, ny, _ = (v[0] for v in spec.object.shape.contacts(np.array([phi]), spec.planner.samples,
                                                                    spec.planner.vertex_normals))
    # normals pointing forward (n_x > 0.2) whose bat direction theta1 + theta2 (n = -l2_perp, the
    # face of the text) puts theta2 in the standard branch
    psi = np.arctan2(ny, nx) + np.pi / 2
    theta2_all = np.mod(psi - theta1 + 0.9, 2 * np.pi) - 0.9
    u2_lam = draw(fl(0.2, 0.8))
    usable = [k for k in np.flatnonzero((nx > 0.2) & (theta2_all <= 3.0) & (np.abs(theta2_all - 3.0) >= 0.05))
              if _joint_time_fraction(abs(theta2_all[k] - 3.0), tau, d2, w2, u2_lam) is not None]
    assume(len(usable) > 0)
    i = int(usable[draw(st.integers(0, len(usable) - 1))])
    theta2 = float(theta2_all[i])
    dtheta2 = theta2 - 3.0
    u2 = _joint_time_fraction(abs(dtheta2), tau, d2, w2, u2_lam)
    th1d = dtheta1 / (tau * (1 - u1 / 2))
    th2d = dtheta2 / (tau * (1 - u2 / 2))
    # the contact on the bat, the object's centre behind it
    n = np.array([nx[i], ny[i]])
    l1h = np.array([np.cos(theta1), np.sin(theta1)])
    l2h = np.array([np.cos(theta1 + theta2), np.sin(theta1 + theta2)])
    a = draw(fl(A.l2 + 0.03, A.l2 + A.lb - 0.03))
    p = A.l1 * l1h + a * l2h
    o = p - np.array([rx[i], ry[i]])
    # approaching contact: the object's contact-point velocity against the bat's, along n
    vx, vy, w = draw(fl(-5, -2)), draw(fl(-2, 3)), draw(fl(-15, 15))
    v_o = np.array([vx - w * ry[i], vy + w * rx[i]])
    v_b = A.l1 * th1d * perp(l1h) + a * (th1d + th2d) * perp(l2h)
    assume(n @ (v_o - v_b) <= -0.3)
    impact, energy_model = draw(st.sampled_from(MODELS)), draw(st.sampled_from(MODELS))
    e = draw(fl(0.3, 1.0))
    free = bat_opt.model.flight.FreeFlight.through((o[0], o[1], vx, vy, phi, w), t_hit, g)
    data = {"object": obj,
            "throw": {"position": list(free.position), "velocity": list(free.velocity), "angle": free.angle,
                      "angular_velocity": w},
            "task": {"target": [3.0, 0.0], "restitution": e},
            "model": {"impact": impact, "energy": energy_model, "gravity": g}}
    P = bat_opt.problem_from_dict(data)
    sim = resimulate(P, t_hit, (theta1, theta2), (th1d, th2d))
    assume(abs(sim.gap) <= 1e-9 and abs(sim.a - a) <= 1e-9 and sim.impulse > 0)   # the constructed contact
    # the target on the outgoing flight, 1.3 .. 3 m from J1
    Vx, Vy = sim.velocity_after
    R = draw(fl(1.3, 3.0))
    ts = np.linspace(0.0, 3.0, 30001)
    xs, ys = o[0] + Vx * ts, o[1] + Vy * ts - 0.5 * g * ts * ts
    out = np.flatnonzero((np.hypot(xs, ys) >= R) & (xs > 0.3))
    assume(Vx > 0.5 and len(out) > 0)
    j = out[0]
    assume(max(abs(xs[j]), abs(ys[j])) <= 90.0)
    P = P.with_task(target=(float(xs[j]), float(ys[j])))
    return P, (t_hit, (theta1, theta2), (th1d, th2d))


@prop(150)
@given(constructed_hits())
def test_planned_hits_resimulate_to_the_target(constructed):
    """Every plan re-simulates to the target within TARGET_TOL and satisfies every constraint.

    Bug caught: a planner or verification error that shows only on plans (a wrong pose, rate,
    timing, contact or energy reported). The problems are built backwards from hit states the
    planner can find (constructed_hits), so that (almost) every example reaches the assertions:
    with the random throws of bat_opt.analysis.random_problems most examples had no plan."""
    P, (t_hit, theta, theta_dot) = constructed
    # the constructed state itself is a hit (checked with the re-simulation)
    sim0 = resimulate(P, t_hit, theta, theta_dot)
    assert sim0.target_error <= 1e-6 and abs(sim0.gap) <= 1e-9
    plan = discretised.plan(P)
    event(f"status {plan.status.value}")
    assert plan.status != bat_opt.Status.CHECK_FAILED, plan.reason
    # a feasible state exists at t_hit (one of the planner's own candidates), so Algorithm 1 has a
    # plan, at t_hit or earlier
    assert plan.ok, (plan.status, plan.reason)
    assert plan.t_hit <= t_hit + 1e-9
    sim = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    assert sim.target_error <= TARGET_TOL
    checks = check_plan(P, plan, sim)
    for name, v in checks.items():
        tol = TARGET_TOL if name == "target error" else CONTACT_TOL if name == "contact gap" else CONSTRAINT_TOL
        assert v <= tol, f"{name} violated by {v}"
    # the plan's reported contact is the one the arm pose actually makes
    assert np.hypot(*np.subtract(sim.contact_point, plan.contact_point)) <= SAME_CONTACT_TOL
    assert np.allclose(sim.contact_normal, plan.contact_normal, atol=1e-9)
    # the reported energy is E of the state, in the plan's model
    assert plan.energy == pytest.approx(
        energy(P.arm, *plan.theta, *plan.theta_dot, P.model.energy, P.model.gravity), abs=1e-9)
    # minimum energy over the feasible interval [eta_a, eta_b] that holds theta1_dot
    eta_a, eta_b = plan.eta
    assert eta_a - 1e-12 <= plan.theta_dot[0] <= eta_b + 1e-12
    th1, th2 = plan.theta
    nx, ny = sim.contact_normal
    lam1, lam2 = lambdas(P.arm, th1, th2, sim.a, nx, ny, plan.v_bn)
    assert lam1 + lam2 * plan.theta_dot[0] == pytest.approx(plan.theta_dot[1], abs=1e-9)
    xs = np.linspace(eta_a, eta_b, 101)
    ys = lam1 + lam2 * xs
    E = energy(P.arm, th1, th2, xs, ys, P.model.energy, P.model.gravity)
    assert np.all(E >= plan.energy - 1e-9)
    # and every state of that interval is feasible (26), (31), Omega
    q0 = P.task.initial_pose
    l, r = timing_bounds(th1 - q0[0], th2 - q0[1], xs, ys, *P.arm.phi, plan.t_hit - P.task.planning_latency)
    assert np.all(l <= r + 1e-9)
    assert np.all(xs * (th1 - q0[0]) > 0) and np.all(ys * (th2 - q0[1]) > 0)
    assert np.all(np.abs(xs) <= P.arm.omega[0] + 1e-9) and np.all(np.abs(ys) <= P.arm.omega[1] + 1e-9)


def test_planner_is_not_vacuous_on_reachable_throws():
    """Guard for the property above: on 60 seeded throws of the same family a good share is
    planned (about a third with the fixes reported; far fewer plans would make the property
    test vacuous), none fails its own verification, and none is called out of reach."""
    statuses = [discretised.plan(P).status for P, _, _ in seeded_throws(60, seed=1)]
    assert bat_opt.Status.CHECK_FAILED not in statuses
    assert sum(s is bat_opt.Status.OK for s in statuses) >= 12, statuses
    assert bat_opt.Status.OUT_OF_REACH not in statuses, \
        f"{statuses.count(bat_opt.Status.OUT_OF_REACH)} throws that pass within 0.8 m of J1 were called out of reach"
