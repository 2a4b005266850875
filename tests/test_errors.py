"""One base for every error bat_opt raises at its user: ``except BatOptError`` catches each of
them, each keeps its builtin base (callers catching ValueError, ImportError or RuntimeError still
catch it), and a bad value given to a library function is a BatOptError whose message names the
argument and the value."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest

from bat_opt.analysis.sweep import SweepError
from bat_opt.cli.common import UsageError
from bat_opt.errors import BatOptError, InvalidArgument
from bat_opt.extras import MissingExtra
from bat_opt.model.drag import Drag
from bat_opt.model.shapes import ShapeError
from bat_opt.model.shapes.base import shape_class
from bat_opt.parallel import SchedulerError
from bat_opt.planners import PlannerError
from bat_opt.problem import ProblemError
from bat_opt.sim.closed_loop import LoopSettings
from bat_opt.sim.estimation import EstimationError
from bat_opt.sim.world import Camera

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("cls, builtin", [
    (ShapeError, ValueError), (ProblemError, ValueError), (PlannerError, ValueError),
    (EstimationError, ValueError), (SweepError, ValueError), (InvalidArgument, ValueError),
    (MissingExtra, ImportError), (SchedulerError, RuntimeError), (UsageError, Exception),
])
def test_every_error_class_is_a_bat_opt_error_and_keeps_its_builtin_base(cls, builtin):
    """Bugs caught: an error class moved under BatOptError that lost its ValueError base (a
    user's ``except ValueError`` would stop catching it), or one left outside BatOptError."""
    assert issubclass(cls, BatOptError) and issubclass(cls, builtin)


def test_every_error_class_defined_in_the_package_derives_from_bat_opt_error():
    """Every class named ...Error (or MissingExtra) in bat_opt and formulations derives from
    BatOptError: found by reading the source, so a class added later is checked too (bug caught: a
    new error class on a bare ValueError that the CLI would print as a traceback)."""
    found = []
    for path in sorted((ROOT / "bat_opt").rglob("*.py")) + sorted((ROOT / "formulations").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and (node.name.endswith("Error") or node.name == "MissingExtra"):
                bases = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases}
                found.append((path.relative_to(ROOT).as_posix(), node.name, bases))
    assert len(found) >= 9
    for rel, name, bases in found:
        if name == "BatOptError":
            continue
        assert bases & {"BatOptError", "InvalidArgument", "ProblemError", "ShapeError"}, (rel, name, bases)


@pytest.mark.parametrize("call, value", [
    (lambda: Drag(cd=-0.5, area=0.01), "drag.cd = -0.5"),
    (lambda: Drag(cd=0.5, area=0.01).k(0.0), "mass = 0.0"),
    (lambda: Camera(rate=0.0), "camera.rate = 0.0"),
    (lambda: Camera(drop_probability=1.5), "1.5"),
    (lambda: LoopSettings(mode="sometimes"), "'sometimes'"),
    (lambda: shape_class("blob"), "'blob'"),
    (lambda: Camera(sigma_position=math.nan), "nan"),
])
def test_a_bad_argument_is_a_bat_opt_error_naming_the_value(call, value):
    """Bug caught: a bad value given to a library constructor raised as a bare ValueError, which
    the command line would not recognise as the user's error (a traceback instead of one line)."""
    with pytest.raises(BatOptError) as info:
        call()
    assert isinstance(info.value, ValueError) and value in str(info.value)
