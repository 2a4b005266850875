"""Each problem-file key is declared once (bat_opt.schema.key on its table's dataclass), and the
file reader, the CLI's planning flags and the reference page all read that declaration.

The expectations here are written out by hand from the physics and from what the reader did before
the declarations existed, not read off the declarations: a bound that flips from open to closed,
a limit that goes missing, a unit that changes or a flag that disappears from one subcommand is
caught, not reproduced."""

from __future__ import annotations

import dataclasses
import tomllib

import pytest

from bat_opt.model.arm import Arm
from bat_opt.model.flight import FreeFlight
from bat_opt.problem import (TABLES, Model, PlannerSettings, ProblemError, Task, Wam, default_problem,
                             problem_from_dict, read_table)
from bat_opt.sim.worlds import WORLD_TABLES, Controller, Sim
from bat_opt.schema import Key, keys_of

from conftest import ROOT

DEFAULT = tomllib.loads((ROOT / "bat_opt" / "data" / "default.toml").read_text(encoding="utf-8"))


def _check(table: str, key: str, value):
    """The one table's validation of ``[table] key = value`` (the rest of the table: the default
    problem's): None if accepted, else the error's text."""
    data = dict(DEFAULT.get(table, {}))
    data[key] = value
    if table == "object" and key in ("radius",):
        data = {"shape": "circle", "radius": value, "mass": 0.0027, "inertia": 7.2e-7}
    try:
        read_table(data, table, {**TABLES, **WORLD_TABLES}[table].keys)
    except ProblemError as e:
        return str(e)
    return None


# (table, key, accepted, refused, the words of the refusal): the bounds as physics and the limits
# of a batting problem set them, written out independently of the declarations
BOUNDS = [
    ("object", "mass", [1e-6, 1000.0], [0.0, -1.0, 1000.5], "must be"),
    ("object", "inertia", [1e-12, 1000.0], [0.0, 1e4], "must be"),
    ("object", "radius", [0.02, 10.0], [10.01], "must be at most 10 m in magnitude"),
    ("throw", "velocity", [[30.0, 40.0], [-50.0, 0.0]], [[30.0, 40.1], [0.0, -50.01]], "must be a speed <= 50 m/s"),
    ("throw", "position", [[-100.0, 100.0]], [[100.1, 0.0], [0.0, -100.1]],
     "must have both components in [-100, 100] m"),
    ("throw", "angle", [-1000.0, 1000.0], [1000.5, -1000.5], "must be in [-1000, 1000] rad"),
    ("task", "restitution", [0.0, 1.0, 0.777], [-1e-9, 1.0 + 1e-9], "must be in [0, 1]"),
    ("task", "friction", [0.0, 10.0], [-0.1], "must be >= 0"),
    ("task", "friction", [], [10.5], "must be at most 10"),
    ("task", "planning_latency", [0.0, 10.0], [-1e-3], "must be >= 0 s"),
    ("task", "hit_time", [1e-9, 60.0], [0.0, -0.1], "must be > 0 s"),
    ("task", "hit_time", [], [60.5], "must be at most 60 s"),
    ("arm", "l1", [1e-9, 10.0], [0.0, 10.5], "must be"),
    ("arm", "omega", [[1e-9, 1000.0]], [[0.0, 5.0], [1.0, 1000.5]], "must have both components in (0, 1000] rad/s"),
    ("arm", "theta1_range", [[-100.0, 100.0]], [[-100.5, 0.0]], "must have both components in [-100, 100] rad"),
    ("model", "gravity", [1e-9, 100.0], [0.0, 100.5], "must be"),
    ("planner", "samples", [2, 100_000], [1, 100_001], "must be an integer in [2, 100000]"),
    ("planner", "vertex_normals", [1, 1000], [0, 1001], "must be an integer in [1, 1000]"),
    ("planner", "min_feasible", [1, 10**6], [0], "must be an integer >= 1"),
    ("planner", "time_step", [1e-4, 1.0], [9e-5, 1.01], "must be in [0.0001, 1] s"),
    ("wam", "rate", [10.0, 10_000.0], [9.9, 10_000.1], "must be in [10, 10000] Hz"),
    ("wam", "joint2_sign", [1.0, -1.0], [0.0, 0.5, 2.0], "must be one of 1.0, -1.0"),
    ("sim", "drop", [0.0, 0.999], [1.0, -0.01], "must be in [0, 1)"),
    ("sim", "drag_spread", [0.0, 0.9], [0.91], "must be at most 0.9"),
    ("sim", "camera_latency", [0.0, 10.0], [10.5], "must be at most 10 frames"),
    ("controller", "latency_cycles", [0, 50], [-1, 51], "must be an integer in [0, 50]"),
    ("controller", "armature", [[0.0, 0.0], [0.19, 0.035]], [[-1e-6, 0.0]], "must have both components in [0, "),
    ("controller", "pd_limit", [[20.0, 15.0]], [[0.0, 15.0]], "must have both components in (0, 100000] N m"),
]


@pytest.mark.parametrize("table, key, accepted, refused, words", BOUNDS,
                         ids=[f"{t}.{k}-{i}" for i, (t, k, *_) in enumerate(BOUNDS)])
def test_each_key_accepts_its_bounds_and_refuses_past_them_with_a_message_naming_it(table, key, accepted, refused,
                                                                                      words):
    """Bugs caught: an open bound declared closed (a massless object, a zero hit time accepted) or
    the reverse (restitution 1 refused), a lost limit (1e4 kg accepted), a message that does not
    name the key and the value or says the wrong unit."""
    for v in accepted:
        assert _check(table, key, v) is None, (table, key, v)
    for v in refused:
        err = _check(table, key, v)
        assert err is not None, (table, key, v)
        assert err.startswith(f"{table}.{key} = ") and words in err, err


def test_every_numeric_key_has_a_bound_and_every_key_a_help():
    """Bugs caught: a key added without bounds (a float that can overflow the model reaches the
    planner unchecked), or without the help the reference and --help show."""
    for table, t in {**TABLES, **WORLD_TABLES}.items():
        for name, k in t.keys.items():
            assert k.help.strip(), f"{table}.{name}"
            if k.kind in ("float", "int", "vec2", "range", "vertices"):
                bounded = k.choices is not None or k.limit is not None or (k.lo is not None and k.hi is not None) \
                    or (k.kind == "int" and k.lo is not None)
                assert bounded, f"{table}.{name} has no bound"


@pytest.mark.parametrize("cls, table", [(Task, "task"), (Model, "model"), (PlannerSettings, "planner"),
                                        (Wam, "wam"), (Sim, "sim"), (Controller, "controller"), (Arm, "arm"),
                                        (FreeFlight, "throw")])
def test_a_tables_keys_are_its_dataclass_fields_with_the_same_defaults(cls, table):
    """The declaration is the field: a table's keys are exactly its dataclass's declared fields,
    in order, and each Key's default is the field's (what an omitted key gets). Bug caught: a
    schema kept beside the dataclass that drifts from it (a new field that no file can set, a
    default documented as 0.8 while the dataclass gives 0.9)."""
    tables = {**TABLES, **WORLD_TABLES}
    declared = {f.name: f for f in dataclasses.fields(cls) if "key" in f.metadata}
    assert list(tables[table].keys) == list(declared) == list(keys_of(cls))
    for name, f in declared.items():
        k = tables[table].keys[name]
        if f.default is dataclasses.MISSING:
            assert k.required
        else:
            assert not k.required and k.default == f.default


def test_the_default_problem_gets_the_dataclass_defaults_for_the_keys_it_omits():
    """Bug caught: a reader that fills an omitted key from somewhere other than its declaration."""
    P = default_problem()
    assert P.task.friction == 0.0 and P.task.hit_time is None and P.planner.samples == 400
    assert P.arm == Arm() and P.wam == Wam()
    assert P.model.gravity == 9.8   # the default file sets it (Figs. 5-6); the library's default is 9.81
    assert Model().gravity == pytest.approx(9.81)


def test_a_keys_choices_are_read_when_checked():
    """A Key's choices may be a registry, read at check time (a strategy registered after import
    is accepted); a bad kind is refused at declaration."""
    choices = ["a"]
    k = Key("str", "x", choices=choices)
    assert k.violation("b") == 'must be one of "a"'
    choices.append("b")
    assert k.violation("b") is None
    with pytest.raises(ValueError, match="kind"):
        Key("complex", "x")


def test_a_polygon_vertex_beyond_the_size_limit_is_refused_however_nested():
    """Bug caught: a magnitude check that looks at the list, not the numbers in it."""
    data = {"shape": "polygon", "vertices": [[0.05, 0.0], [0.0, 0.05], [-10.5, 0.0]], "mass": 0.01, "inertia": 1e-5}
    with pytest.raises(ProblemError, match=r"object.vertices = .*must be at most 10 m in magnitude"):
        read_table(data, "object", TABLES["object"].keys)


def test_problem_files_and_flags_share_one_validation():
    """The file and the planning flags go through the same declaration: --samples 1 and
    samples = 1 are refused with the same bound. Bug caught: a flag with its own, different check."""
    from bat_opt.cli.common import PROBLEM_FLAGS

    flags = {(table, key): flag for flag, table, key, _, _ in PROBLEM_FLAGS}
    assert flags == {(t, n): k.flag for t, tb in TABLES.items() for n, k in tb.keys.items() if k.flag}
    assert {("planner", "samples"), ("task", "friction"), ("model", "swing")} <= set(flags)
    data = {t: dict(v) for t, v in DEFAULT.items()}
    data.setdefault("planner", {})["samples"] = 1
    with pytest.raises(ProblemError, match=r"planner.samples = 1: must be an integer in \[2, 100000\]"):
        problem_from_dict(data)
    with pytest.raises(ProblemError, match=r"planner.samples = 1: must be an integer in \[2, 100000\]"):
        default_problem().with_settings(samples=1)
