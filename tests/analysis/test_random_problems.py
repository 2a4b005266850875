"""The seeded random problems of ``compare --random`` (bat_opt.analysis.random_problems): a seed
and a generator version name the same throws for good, and version 2 draws every built-in shape,
the capsule included, with the inertia of a uniform plate."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from bat_opt.analysis.random_problems import LATEST, VERSIONS, random_problems
from bat_opt.errors import InvalidArgument
from bat_opt.model.shapes import SHAPES


def test_version_1_draws_the_throws_it_always_drew():
    """Seed 11's first twelve shapes and its eighth throw, as the generator drew them before the
    versions existed (recorded from commit a4b202c). Bug caught: a change to the generator that
    silently moves every documented measurement (they were all taken on version 1)."""
    P = random_problems(12, 11, version=1)
    assert [p.object.shape.kind for p in P] == ["circle", "polygon", "polygon", "circle", "ellipse", "circle",
                                                 "circle", "ellipse", "circle", "ellipse", "ellipse", "polygon"]
    assert P[7].flight.position == pytest.approx((0.9679416174175451, -1.2780591605940588), rel=1e-12)
    assert P[7].task.target == pytest.approx((2.8550051942313655, -0.20052965242453413), rel=1e-12)
    assert P[7].task.restitution == pytest.approx(0.738291110421767, rel=1e-12)
    assert P[0].name == "random-11-0"


def test_the_latest_version_draws_every_built_in_shape_about_equally():
    """Bug caught: a generator that never draws a registered shape (compare --random once never drew
    a capsule). 400 draws over 4 shapes: each count is binomial(400, 1/4), 100 +- 8.7; 60 is more
    than 4.6 sigma below."""
    assert LATEST == max(VERSIONS) and set(VERSIONS[LATEST]) == set(SHAPES)
    counts = collections.Counter(p.object.shape.kind for p in random_problems(400, 2))
    assert set(counts) == set(SHAPES) and min(counts.values()) > 60
    assert random_problems(1, 2)[0].name == f"random-v{LATEST}-2-0"


def test_a_random_capsules_inertia_is_a_uniform_plates():
    """The capsule's inertia against a grid integration of r^2 over the stadium (independent of the
    generator's closed form). Bug caught: the half discs' parallel-axis term dropped or doubled
    (the inertia would be off by 20-60 %)."""
    capsules = [p for p in random_problems(40, 8) if p.object.shape.kind == "capsule"][:3]
    assert capsules
    for P in capsules:
        h, r, m = P.object.shape.half_length, P.object.shape.radius, P.object.mass
        n = 1601
        x = np.linspace(-(h + r), h + r, n)
        y = np.linspace(-r, r, n)
        X, Y = np.meshgrid(x, y)
        inside = np.hypot(np.maximum(np.abs(X) - h, 0.0), Y) <= r
        cell = (x[1] - x[0]) * (y[1] - y[0])
        area = inside.sum() * cell
        inertia = m / area * np.sum((X**2 + Y**2)[inside]) * cell
        assert P.object.inertia == pytest.approx(inertia, rel=2e-3)


def test_an_unknown_version_is_an_error_naming_the_known_ones():
    with pytest.raises(InvalidArgument, match="version 3: expected one of 1, 2"):
        random_problems(1, 0, version=3)


def test_the_cli_draws_the_latest_version_and_refuses_a_version_without_random(run):
    """Bug caught: a --random-version that is silently ignored."""
    import json

    code, out, err = run("compare", "--random", "2", "--seed", "3", "--planners", "discretised", "--json")
    assert code == 0, err
    names = [row["problem"] for row in json.loads(out)["rows"]]
    assert names and all(n.startswith(f"random-v{LATEST}-3-") for n in names)
    code, out, err = run("compare", "--random", "2", "--random-version", "1", "--planners", "discretised", "--json")
    assert code == 0 and all(row["problem"].startswith("random-0-") for row in json.loads(out)["rows"])
    code, _, err = run("compare", "examples/capsule.toml", "--random-version", "1")
    assert code == 2 and "--random-version 1: applies to --random only" in err and "Traceback" not in err
