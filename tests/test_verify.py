"""bat_opt.verify on its own: the target-error check judges the plan against the problem it is
given, from a re-simulation, not from the planner's own numbers.

The reference is a closest approach computed here: the object's drag-free state at t_hit from
the problem file's throw (o + V t - (0, g t^2 / 2), written out), flown with the plan's
post-impact velocity on a dense time grid and refined on a finer grid around the grid minimum.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

import bat_opt
from bat_opt.model.constants import CONSTRAINT_TOL, CONTACT_TOL, SAME_CONTACT_TOL, TARGET_TOL
from bat_opt.plan import Status
from bat_opt.planners import discretised
from bat_opt.verify import check_plan, resimulate, verify_plan

#: how far the target is moved, perpendicular to the outgoing flight at its closest approach [m]
SHIFT = 0.05


def _state_at(problem, t):
    """(x, y, vx, vy) of the drag-free throw at t, from the throw's position and velocity."""
    (x0, y0), (vx0, vy0), g = problem.flight.position, problem.flight.velocity, problem.model.gravity
    return x0 + vx0 * t, y0 + vy0 * t - 0.5 * g * t * t, vx0, vy0 - g * t


def _dense_closest_approach(o, V, d, g, horizon=3.0):
    """(t, distance, velocity there) of min |o + V t - (0, g t^2/2) - d| over t in [0, horizon]:
    a grid of 1e-4 s, then a grid of 1e-9 s around its minimum (the distance is smooth, so the
    refined minimum is exact to ~(v dt)^2 / d, far below a nanometre)."""
    def dist(t):
        return np.hypot(o[0] + V[0] * t - d[0], o[1] + V[1] * t - 0.5 * g * t * t - d[1])

    t = np.arange(0.0, horizon, 1e-4)
    k = int(np.argmin(dist(t)))
    fine = np.linspace(max(t[k] - 2e-4, 0.0), t[k] + 2e-4, 400_001)
    j = int(np.argmin(dist(fine)))
    tc = fine[j]
    return tc, float(dist(fine)[j]), np.array([V[0], V[1] - g * tc])


@pytest.fixture(scope="module")
def valid():
    P = bat_opt.default_problem()
    plan = discretised.plan(P)
    assert plan.ok and plan.target_error <= TARGET_TOL
    return P, plan


def test_target_error_check_flags_a_moved_target(valid):
    """Bug caught: verify_plan / check_plan reusing the planner's numbers (the plan's own
    target_error, or its predicted flight) and so reporting ~0 target error for a plan checked
    against a problem whose target it does not reach.

    The default problem's plan, checked against the same problem with the target moved 5 cm
    perpendicular to the outgoing flight, must fail exactly one check, "target error", by the
    5 cm an independent closest approach gives."""
    P, plan = valid
    x, y, _, _ = _state_at(P, plan.t_hit)
    V = np.array(plan.object_velocity_after)
    g = P.model.gravity
    tc, d0, v = _dense_closest_approach((x, y), V, P.task.target, g)
    assert d0 < 1e-6                                  # the plan reaches its own target
    normal = np.array([-v[1], v[0]]) / np.hypot(*v)   # perpendicular to the flight there
    moved_target = tuple(np.asarray(P.task.target) + SHIFT * normal)
    moved = P.with_task(target=moved_target)
    _, want, _ = _dense_closest_approach((x, y), V, moved_target, g)
    # the moved target is on the flight's normal: the closest approach is the shift (the flight's
    # radius of curvature, metres, is far larger than 5 cm), plus the plan's own sub-micron miss
    assert want == pytest.approx(SHIFT, abs=1e-6)

    checked = verify_plan(moved, plan)
    assert checked.status is Status.CHECK_FAILED
    assert set(checked.violations) == {"target error"}, checked.violations
    assert checked.violations["target error"] == pytest.approx(want, abs=1e-8)
    assert checked.target_error == pytest.approx(want, abs=1e-8)
    assert "target error" in checked.reason
    # check_plan on its own says the same, and passes every other check
    checks = check_plan(moved, plan)
    assert checks["target error"] == pytest.approx(want, abs=1e-8)
    tol = {"contact gap": CONTACT_TOL, "same contact": SAME_CONTACT_TOL}
    assert all(v <= tol.get(k, CONSTRAINT_TOL) for k, v in checks.items() if k != "target error"), checks
    # and against its own problem the plan still passes
    again = verify_plan(P, plan)
    assert again.ok and again.target_error == pytest.approx(d0, abs=1e-8)


# --- crafted plans that must fail one check each -------------------------------------------------

def _hand_contact_velocity(problem, plan):
    """(n, v_n): the plan's contact normal and the normal contact velocity v_n = n . (v_o - v_b)
    [m/s] at its contact, written out here: the object's point moves at V + omega r_perp (the
    drag-free throw at t_hit, r from its centre to the contact), the bat's point at distance a =
    |p - J2| from J2 at l1 theta1_dot l1_perp + a (theta1_dot + theta2_dot) l2_perp."""
    x, y, vx, vy = _state_at(problem, plan.t_hit)
    w = problem.flight.angular_velocity
    p, n = np.array(plan.contact_point), np.array(plan.contact_normal)
    r = p - np.array([x, y])
    v_o = np.array([vx - w * r[1], vy + w * r[0]])
    (th1, th2), (w1, w2) = plan.theta, plan.theta_dot
    arm = problem.arm
    l1p = np.array([-np.sin(th1), np.cos(th1)])
    l2p = np.array([-np.sin(th1 + th2), np.cos(th1 + th2)])
    a = np.hypot(*(p - arm.l1 * np.array([np.cos(th1), np.sin(th1)])))
    v_b = arm.l1 * w1 * l1p + a * (w1 + w2) * l2p
    return n, float(n @ (v_o - v_b)), v_b


def test_a_plan_whose_contact_moved_one_centimetre_fails_same_contact(valid):
    """Bug caught: the "same contact" check comparing the plan's contact with itself (or with any
    number the planner reported) instead of with the contact the re-simulation finds from the arm
    pose and the object's state. The plan's pose and rates are untouched, its reported contact
    moved 1 cm along the bat: exactly one check fails, "same contact", by the 1 cm."""
    P, plan = valid
    n = np.array(plan.contact_normal)
    moved = replace(plan, contact_point=tuple(np.array(plan.contact_point) + 0.01 * np.array([-n[1], n[0]])))
    checked = verify_plan(P, moved)
    assert checked.status is Status.CHECK_FAILED
    assert set(checked.violations) == {"same contact"}, checked.violations
    assert checked.violations["same contact"] == pytest.approx(0.01, abs=1e-9)
    # a move far below the tolerance is the same contact
    assert verify_plan(P, replace(plan, contact_point=tuple(np.array(plan.contact_point) + 0.1 * SAME_CONTACT_TOL * n))).ok


@pytest.mark.parametrize("field", ["contact_point", "contact_normal", "theta_dot"])
def test_a_plan_with_a_nan_fails(valid, field):
    """Bug caught: a check that lets NaN through (``v > tol`` is False for NaN, so a NaN
    violation passes), or a finiteness test that misses a field: a plan with a NaN contact
    point, contact normal or joint rate must not verify."""
    P, plan = valid
    checked = verify_plan(P, replace(plan, **{field: (math.nan, getattr(plan, field)[1])}))
    assert checked.status is Status.CHECK_FAILED, field
    assert not checked.ok


def test_a_nan_violation_fails_whichever_check_it_is_in(valid, monkeypatch):
    """Bug caught: verify_plan comparing a violation with ``v > tol`` (NaN passes) instead of
    ``not v <= tol``. Every check in turn returns NaN, the others 0: each must demote the plan and
    be named."""
    import bat_opt.verify as verify

    P, plan = valid
    names = list(check_plan(P, plan))
    assert len(names) >= 15
    for name in names:
        monkeypatch.setattr(verify, "check_plan", lambda *a, _n=name, **k: {m: (math.nan if m == _n else 0.0) for m in names})
        checked = verify.verify_plan(P, plan)
        assert checked.status is Status.CHECK_FAILED and set(checked.violations) == {name}, name


def test_a_plan_whose_contact_separates_fails_14(valid):
    """Bug caught: condition (14) checked with an offset or the wrong sign (a mutation that
    accepted contacts separating at under 1 m/s passed the suite), so that a bat that never
    reaches the object verifies. The plan's rates scaled so that the contact separates at
    0.5 m/s (v_n = n . (v_o - v_b) computed here by hand, not by the re-simulation): the violation
    of "(14) approaching contact" is that 0.5 m/s, and the re-simulation applies no impulse."""
    P, plan = valid
    n, v_n, v_b = _hand_contact_velocity(P, plan)
    assert v_n < -1.0          # the valid plan approaches, fast
    v_on = v_n + float(n @ v_b)
    s = (v_on - 0.5) / float(n @ v_b)      # v_n(s) = v_on - s n.v_b = +0.5
    slow = replace(plan, theta_dot=tuple(s * np.array(plan.theta_dot)))
    assert _hand_contact_velocity(P, slow)[1] == pytest.approx(0.5, abs=1e-12)
    checked = verify_plan(P, slow)
    assert checked.status is Status.CHECK_FAILED
    assert checked.violations["(14) approaching contact"] == pytest.approx(0.5, abs=1e-9)
    sim = resimulate(P, slow.t_hit, slow.theta, slow.theta_dot)
    assert sim.impulse == 0.0 and sim.v_n == pytest.approx(0.5, abs=1e-9)
    # and a contact that approaches at 0.5 m/s passes (14) (it misses the target: other checks)
    s = (v_on + 0.5) / float(n @ v_b)
    checks = check_plan(P, replace(plan, theta_dot=tuple(s * np.array(plan.theta_dot))))
    assert checks["(14) approaching contact"] == 0.0


def test_the_approach_speed_of_the_valid_plan_is_the_hand_one(valid):
    """Bug caught: the re-simulation's v_n from the wrong bat point (a measured from J1, or the
    elbow's rate) or the wrong sign of the spin term: its v_n against the hand one."""
    P, plan = valid
    _, v_n, _ = _hand_contact_velocity(P, plan)
    assert resimulate(P, plan.t_hit, plan.theta, plan.theta_dot).v_n == pytest.approx(v_n, abs=1e-12)


def test_a_plan_whose_normal_is_turned_fails_same_normal(valid):
    """Bug caught: a plan's contact normal never compared with the bat's (a NaN or a turned normal
    verified before this check existed; the trajectory and the plots use the plan's). The normal
    turned by 0.01 rad about the contact: only "same normal" fails, by |n' - n| = 2 sin(0.005)."""
    P, plan = valid
    c, s = math.cos(0.01), math.sin(0.01)
    nx, ny = plan.contact_normal
    checked = verify_plan(P, replace(plan, contact_normal=(c * nx - s * ny, s * nx + c * ny)))
    assert checked.status is Status.CHECK_FAILED
    assert set(checked.violations) == {"same normal"}, checked.violations
    assert checked.violations["same normal"] == pytest.approx(2 * math.sin(0.005), rel=1e-9)


def test_theta2_is_checked_in_the_branch_the_swing_runs_in(valid):
    """Bug caught: verify holding theta2 to the standard branch's Theta_2 (arm.theta2_range)
    instead of the problem's branch: a plan in the mirrored branch would fail, and one outside it
    pass. The default plan (theta2 = 2.113 rad, standard) checked against the same problem with
    WAM joint 3 turned (the mirrored branch, Theta_2 = [-3.1, 0.9]) fails "Theta_2" by
    theta2 - 0.9, and nothing else."""
    P, plan = valid
    mirrored = replace(P, arm=replace(P.arm, theta2_branch="mirrored"))
    assert mirrored.theta2_limits == (-3.1, 0.9)
    checked = verify_plan(mirrored, plan)
    assert checked.status is Status.CHECK_FAILED
    assert set(checked.violations) == {"Theta_2"}, checked.violations
    assert checked.violations["Theta_2"] == pytest.approx(plan.theta[1] - 0.9, abs=1e-12)
