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
