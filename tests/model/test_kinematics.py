"""Forward kinematics' velocities: bat_opt.model.arm.point_velocity (the elbow and bat-tip speeds
the exported commands and the README report) against a finite difference of the positions; and
the inverse kinematics' failure codes on contacts built by hand from poses."""

import numpy as np
import pytest

from bat_opt.model.arm import bat_point, inverse_kinematics, point_velocity

from conftest import ARM

#: central-difference step [s]: the truncation error h^2 |x'''| / 6 (|x'''| <= l |w|^3 ~ 1e2 m/s^3
#: here) and the round-off 1e-16 / h are both ~1e-10 m/s
H = 1e-6


@pytest.mark.parametrize("a", [0.0, ARM.l2 + ARM.lb], ids=["elbow", "tip"])
def test_point_velocity_is_the_time_derivative_of_bat_point(a):
    """Bug caught: a wrong joint rate in (24), e.g. link 2's angular rate taken as theta2_dot
    instead of the absolute theta1_dot + theta2_dot (or a dropped l1 theta1_dot term).

    Along theta(t) = theta + theta_dot t the point at distance a from J2 moves with the
    central difference (p(h) - p(-h)) / 2h, for random poses and rates (rates up to the
    Omega limits and beyond, both signs, so theta1_dot is never negligible)."""
    rng = np.random.default_rng(20240611)
    for _ in range(200):
        th = rng.uniform(-np.pi, np.pi, 2)
        thd = rng.uniform([-2.0, -8.0], [2.0, 8.0])
        p = lambda t: np.array(bat_point(ARM, th[0] + thd[0] * t, th[1] + thd[1] * t, a))
        fd = (p(H) - p(-H)) / (2 * H)
        got = np.array(point_velocity(ARM, th[0], th[1], thd[0], thd[1], a))
        np.testing.assert_allclose(got, fd, rtol=0, atol=1e-7)


def test_point_velocity_of_the_elbow_ignores_theta2_dot():
    """Bug caught: an elbow velocity that depends on theta2_dot (a term of link 2 not scaled by
    a). The elbow J2 (a = 0) moves with link 1 only: |v| = l1 |theta1_dot| whatever theta2_dot."""
    for th1, th2, w1, w2 in [(0.3, 1.2, 0.7, -4.0), (-0.2, 2.5, -0.85, 5.0)]:
        v = np.hypot(*point_velocity(ARM, th1, th2, w1, w2, 0.0))
        assert v == pytest.approx(ARM.l1 * abs(w1), rel=1e-12)


# --- the IK's failure codes, by hand -----------------------------------------------------------

def _contact_of_pose(th1, th2, a, face=1.0):
    """The contact point at distance a from J2 along link 2 of the pose (th1, th2) and the unit
    normal face * l2_perp there, written out: J2 = l1 (cos th1, sin th1), p = J2 + a l2_hat."""
    l2h = np.array([np.cos(th1 + th2), np.sin(th1 + th2)])
    p = ARM.l1 * np.array([np.cos(th1), np.sin(th1)]) + a * l2h
    return p, face * np.array([-l2h[1], l2h[0]])


def _own_configuration(th1, n):
    """Which configuration of (20), theta1 = alpha + s beta (index 0: s = +1, 1: s = -1), is the
    pose with this theta1: n . p = n . J2 = l1 cos(theta1 - alpha) for any contact on link 2's
    line, so beta = |theta1 - alpha| (wrapped to [0, pi]) and s its sign."""
    d = (th1 - np.arctan2(n[1], n[0]) + np.pi) % (2 * np.pi) - np.pi
    return 0 if d >= 0 else 1


@pytest.mark.parametrize("face", [1.0, -1.0])
@pytest.mark.parametrize("a,why", [(0.2, "short of the bat"), (ARM.l2 + ARM.lb + 0.05, "beyond its tip")])
def test_a_contact_off_the_bat_fails_by_bat_length(face, a, why):
    """Bug caught: the IK's failure codes for (18) and Theta_2 swapped (every elimination count of
    the scan swapped with them, and no test saw it). A pose inside Theta_1 and Theta_2 (theta1 =
    0.5, theta2 = 1.0 rad) touching a point on link 2's line 0.2 m from J2 (link 2 itself, before
    the bat begins at l2 = 0.35) or 5 cm beyond the bat's tip: that configuration of (20) must fail
    by the bat's length, "bat_length", and no other condition."""
    th1, th2 = 0.5, 1.0
    p, n = _contact_of_pose(th1, th2, a, face)
    k = _own_configuration(th1, n)
    t1, t2, aa, masks = inverse_kinematics(ARM, p[0], p[1], n[0], n[1], *ARM.theta2_limits("standard"))
    assert np.isnan(t1[k]) and np.isnan(aa[k])
    assert masks["bat_length"][k], why
    assert not (masks["reach"][k] or masks["theta1_range"][k] or masks["theta2_range"][k])
    # the same pose with the contact on the bat exists, with its own angles (the case is right)
    p, n = _contact_of_pose(th1, th2, 0.5, face)
    t1, t2, aa, masks = inverse_kinematics(ARM, p[0], p[1], n[0], n[1], *ARM.theta2_limits("standard"))
    assert (t1[k], t2[k], aa[k]) == pytest.approx((th1, th2, 0.5), abs=1e-12)


@pytest.mark.parametrize("face", [1.0, -1.0])
def test_a_pose_outside_theta2_fails_by_theta2_and_exists_in_the_other_branch(face):
    """Bug caught: the failure codes for (18) and Theta_2 swapped, or the branch's Theta_2 not
    applied. The pose theta1 = 0.5, theta2 = -1.5 rad touching the bat 0.5 m from J2: theta2 is
    outside the standard branch's [-0.9, 3.1] (and -1.5 + 2 pi = 4.78 too), inside the mirrored
    [-3.1, 0.9]. In the standard branch that configuration fails by "theta2_range" only; in the
    mirrored one it is the pose."""
    th1, th2 = 0.5, -1.5
    p, n = _contact_of_pose(th1, th2, 0.5, face)
    k = _own_configuration(th1, n)
    t1, _, _, masks = inverse_kinematics(ARM, p[0], p[1], n[0], n[1], *ARM.theta2_limits("standard"))
    assert np.isnan(t1[k])
    assert masks["theta2_range"][k]
    assert not (masks["reach"][k] or masks["theta1_range"][k] or masks["bat_length"][k])
    t1, t2, aa, masks = inverse_kinematics(ARM, p[0], p[1], n[0], n[1], *ARM.theta2_limits("mirrored"))
    assert (t1[k], t2[k], aa[k]) == pytest.approx((th1, th2, 0.5), abs=1e-12)
    assert not any(m[k] for m in masks.values())


def test_a_pose_outside_theta1_and_an_unreachable_line_fail_by_their_codes():
    """Bug caught: the codes of (19) and Theta_1 swapped with each other or with the later ones.
    theta1 = -0.6 rad is below Theta_1's -0.429 (and -0.6 + 2 pi = 5.68 above 3.571): that
    configuration fails by "theta1_range". A line whose distance from J1, |n . p|, exceeds l1 has
    no configuration: both fail by "reach"."""
    p, n = _contact_of_pose(-0.6, 1.0, 0.5)
    k = _own_configuration(-0.6, n)
    t1, _, _, masks = inverse_kinematics(ARM, p[0], p[1], n[0], n[1], *ARM.theta2_limits("standard"))
    assert np.isnan(t1[k]) and masks["theta1_range"][k] and not masks["reach"][k]
    t1, _, _, masks = inverse_kinematics(ARM, 0.0, ARM.l1 + 0.01, 0.0, 1.0, *ARM.theta2_limits("standard"))
    assert np.all(np.isnan(t1)) and np.all(masks["reach"])
    assert not any(np.any(masks[m]) for m in ("theta1_range", "bat_length", "theta2_range"))
