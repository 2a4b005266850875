"""The Plan type: a core (status, reason, hit state, timing, contact, energy) and typed parts
(Prediction, ScanReport, SolverReport, an opaque warm start), built with Plan.of / Plan.failed and
changed with Plan.replaced, with each part's fields readable on the plan."""

import dataclasses
import math

import pytest

from bat_opt import Plan, Prediction, ScanReport, SolverReport, Status, default_problem, solve
from bat_opt.plan import PARTS


def test_every_part_field_is_read_on_the_plan_from_its_own_part():
    """Each field of each part, set to a value of its own through replaced(), reads back on the
    plan and in its part and nowhere else (bugs caught: a shortcut reading another field, as
    spread -> flight_time; replaced() putting a field in the wrong part or the core)."""
    plan = Plan.of(default_problem(), "discretised")
    values = {}
    for part, cls in PARTS.items():
        for k, f in enumerate(dataclasses.fields(cls)):
            kind = type(getattr(cls(), f.name))
            values[f.name] = {float: 1000.0 + k, int: 100 + k, str: f"{part}-{f.name}", dict: {f.name: 1},
                              tuple: (float(k), -float(k))}[kind]
    changed = plan.replaced(**values)
    for part, cls in PARTS.items():
        for f in dataclasses.fields(cls):
            assert getattr(changed, f.name) == values[f.name] == getattr(getattr(changed, part), f.name), f.name
    assert (changed.status, changed.planner, changed.t_hit) == (plan.status, plan.planner, plan.t_hit)
    assert changed.replaced(solver_state={"x": 1}).warm == {"x": 1} == changed.replaced(solver_state={"x": 1}).solver_state


def test_a_name_that_is_no_field_is_refused():
    """replaced() with a misspelt name, or dataclasses.replace with a part's field, is a TypeError
    (bug caught: a field written nowhere, silently)."""
    plan = Plan.of(default_problem(), "discretised")
    with pytest.raises(TypeError):
        plan.replaced(target_eror=0.1)
    with pytest.raises(TypeError):
        dataclasses.replace(plan, target_error=0.1)


def test_a_plan_holds_its_parts_and_keeps_its_json():
    """A verified plan's re-simulated outcome is in its Prediction, the scan's counters in its
    ScanReport, the NLP's in its SolverReport; the JSON keeps the flat names users read."""
    disc, nlp = solve(default_problem()), solve(default_problem(), "nlp")
    assert disc.ok and nlp.ok
    assert isinstance(disc.prediction, Prediction) and math.isfinite(disc.prediction.target_error)
    assert isinstance(disc.scan, ScanReport) and disc.scan.hit_times_scanned > 0
    assert isinstance(nlp.solver_report, SolverReport) and nlp.solver_report.starts >= 1 and nlp.solver_report.solver
    d = nlp.to_dict()
    for key in ("target_error", "flight_time", "spread", "hit_times_scanned", "feasible_states", "solver_status",
                "solver", "iterations", "starts", "refinement"):
        assert key in d, key
    assert d["target_error"] == nlp.prediction.target_error and d["starts"] == nlp.solver_report.starts
    assert Plan.failed(default_problem(), "x", Status.NO_TIME, "why").reason == "why"
