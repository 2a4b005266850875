"""The closed loop: noiseless it hits every planned throw within 1 mm; a seed reproduces its
summary; Table II's categories are counted right; the filter's prediction is the truth's."""

import math

import numpy as np
import pytest

from bat_opt import load_problem
from bat_opt.model.drag import DragFlight, drag_for, drag_k
from bat_opt.sim import world
from bat_opt.sim.closed_loop import (CATEGORIES, LoopSettings, PredictedFlight, ThrowOutcome, categorize,
                                 simulate, summarize)

from conftest import EXAMPLES


@pytest.fixture(scope="module")
def ball():
    return load_problem(EXAMPLES / "fig8a_pingpong.toml").with_task(hit_time=None)


def test_prediction_matches_the_true_flight_with_drag(ball):
    drag = drag_for(ball.object.shape, ball.object.mass)
    state = np.array([2.0, 0.8, -5.0, 1.5, 0.3, 8.0])
    truth = DragFlight(tuple(state), ball.object.mass, drag, ball.model.gravity)
    pred = PredictedFlight(state, drag_k(drag, ball.object.mass), ball.model.gravity)
    ts = np.linspace(0.0, 0.6, 97)
    got, want = np.stack(pred.at(ts), -1), np.stack(truth.at(ts), -1)
    assert np.max(np.abs(got[:, :2] - want[:, :2])) < 1e-7       # m
    assert np.max(np.abs(got[:, 2:4] - want[:, 2:4])) < 1e-5     # m/s
    assert np.allclose(got[:, 4:], want[:, 4:], atol=1e-12)


@pytest.mark.parametrize("mode", ["plan-once", "replan"])
def test_noiseless_loop_hits_every_planned_throw(ball, mode):
    """No camera or actuation noise: every throw the loop plans reaches the target within 1 mm,
    which proves the loop itself (filter, prediction with drag, the drag correction of the
    target, swing timing, impact) right."""
    out, _ = simulate(ball, 6, seed=3, settings=LoopSettings.noiseless(mode=mode), progress=False)
    planned = [o for o in out if o.planned]
    assert len(planned) >= 3
    for o in planned:
        assert o.touched and o.target_error < 1e-3, (o.index, o.category, o.target_error, o.reason)


def test_a_seed_reproduces_the_summary(ball):
    s = LoopSettings(mode="plan-once")
    a = summarize(simulate(ball, 4, seed=9, settings=s, progress=False)[0])
    b = summarize(simulate(ball, 4, seed=9, settings=s, progress=False)[0])
    for key in ("planned", "table_ii", "median_target_error_m", "miss_sources", "no_plan_fraction"):
        assert a[key] == b[key]


def test_categories_on_constructed_outcomes():
    def o(planned=True, touched=True, err=math.inf, ideal="success"):
        return ThrowOutcome(0, planned=planned, touched=touched, target_error=err, category_without_actuation=ideal)

    cases = [(o(planned=False), "no plan"), (o(touched=False), "missed object"), (o(err=0.05), "success"),
             (o(err=0.1), "close"), (o(err=0.2999), "close"), (o(err=0.3), "missed target"), (o(err=2.0), "missed target")]
    for outcome, want in cases:
        assert categorize(outcome) == want
        outcome.category = want
    s = summarize([c for c, _ in cases])
    assert s["throws"] == 7 and s["planned"] == 6 and s["no_plan_fraction"] == pytest.approx(1 / 7)
    assert [s["table_ii"][c]["count"] for c in CATEGORIES] == [1, 2, 2, 1]
    assert sum(s["table_ii"][c]["percent"] for c in CATEGORIES) == pytest.approx(100.0)
    assert s["miss_sources"] == {"no plan": 1, "actuation": 5}


# --- noisy outcomes against an independent computation ---------------------------------------

def _drag_rhs(k, g):
    """dv/dt = -k |v| v - (0, g), written here (not bat_opt.model.drag's)."""
    def f(t, s):
        x, y, vx, vy = s
        sp = math.hypot(vx, vy)
        return [vx, vy, -k * sp * vx, -g - k * sp * vy]
    return f


#: solve_ivp tolerances of the reference: positions to ~1e-10 m over a second of flight
RTOL, ATOL = 1e-12, 1e-13


def _true_state(throw, k, g, t):
    """The throw's true (x, y, vx, vy) at time t after release, integrated here."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(_drag_rhs(k, g), (0.0, t), list(throw.state0[:4]), method="DOP853", rtol=RTOL, atol=ATOL)
    assert sol.success
    return sol.y[:, -1]


def _closest_with_drag(s0, d, k, g, horizon=3.0):
    """Closest approach to d of the flight with drag from s0 = (x, y, vx, vy): the dense
    solution on a 1e-4 s grid, then a 1e-9 s grid around its minimum (dense output of DOP853
    is accurate to ~the integration tolerance, so the minimum is to ~1e-9 m)."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(_drag_rhs(k, g), (0.0, horizon), list(s0), method="DOP853", dense_output=True,
                    rtol=RTOL, atol=ATOL)
    assert sol.success
    dist = lambda t: np.hypot(*(sol.sol(t)[:2] - np.asarray(d)[:, None]))
    t = np.arange(0.0, horizon, 1e-4)
    i = int(np.argmin(dist(t)))
    fine = np.linspace(max(t[i] - 2e-4, 0.0), min(t[i] + 2e-4, horizon), 400_001)
    return float(np.min(dist(fine)))


def test_noisy_outcomes_match_an_independent_recomputation(ball):
    """Bug caught: the closed loop scoring an outcome wrongly, e.g. counting every touched throw
    as a perfect hit (target_error 0, "success"), scoring the commanded instead of the executed
    (noisy) arm state, or the post-impact flight without drag.

    Noisy ping-pong throws (default camera and actuation noise) with the static contact model,
    so that the impact happens at the commanded time and pose. For each throw: the true object
    state at t_hit integrated here from the release, the impact of the executed arm state by
    bat_opt.verify.resimulate (the independent re-simulation, not the loop), the flight with drag
    integrated here, and its closest approach to the target on a dense grid; the category from
    Sec. V's thresholds (0.1 and 0.3 m). The touch decision is checked too: touched iff the gap is
    within the bat's half-thickness, the contact on the bat and the contact approaching."""
    from bat_opt.model.flight import FreeFlight
    from bat_opt.verify import resimulate

    P = ball
    out, hand = simulate(P, 10, seed=4, settings=LoopSettings(contact="static"), progress=False)
    k = drag_for(P.object.shape, P.object.mass).k(P.object.mass)
    g, d, arm = P.model.gravity, P.task.target, P.arm
    touched = 0
    for o in out:
        if not o.planned:
            assert o.category == "no plan"
            continue
        x, y, vx, vy = _true_state(hand[o.index], k, g, o.t_hit)
        angle = hand[o.index].angle + hand[o.index].angular_velocity * o.t_hit
        at_hit = P.with_flight(FreeFlight((x, y), (vx, vy), angle, hand[o.index].angular_velocity, g))
        sim = resimulate(at_hit, 0.0, *o.executed)
        touches = (abs(sim.gap) <= world.BAT_HALF_THICKNESS and arm.l2 < sim.a <= arm.l2 + arm.lb
                   and sim.impulse > 0)
        assert o.touched == touches, (o.index, sim.gap, sim.a, sim.impulse, o.reason)
        if not touches:
            assert o.category == "missed object" and o.target_error == math.inf
            continue
        touched += 1
        err = _closest_with_drag((x, y, *sim.velocity_after), d, k, g)
        assert o.target_error == pytest.approx(err, abs=1e-6), o.index
        want = "success" if err < 0.1 else "close" if err < 0.3 else "missed target"
        assert o.category == want, (o.index, err)
    assert touched >= 4, f"only {touched} of {len(out)} noisy throws touched: the test would be vacuous"
