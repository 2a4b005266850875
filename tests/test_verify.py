"""bat_opt.verify on its own: the target-error check judges the plan against the problem it is
given, from a re-simulation, not from the planner's own numbers.

The reference is a closest approach computed here: the object's drag-free state at t_hit from
the problem file's throw (o + V t - (0, g t^2 / 2), written out), flown with the plan's
post-impact velocity on a dense time grid and refined on a finer grid around the grid minimum.
"""

import numpy as np
import pytest

import bat_opt
from bat_opt.model.constants import CONSTRAINT_TOL, CONTACT_TOL, SAME_CONTACT_TOL, TARGET_TOL
from bat_opt.plan import Status
from bat_opt.planners import discretised
from bat_opt.verify import check_plan, verify_plan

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
