"""Forward kinematics' velocities: bat_opt.model.arm.point_velocity (the elbow and bat-tip speeds
the exported commands and the README report) against a finite difference of the positions."""

import numpy as np
import pytest

from bat_opt.model.arm import bat_point, point_velocity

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
