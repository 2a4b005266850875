"""The capsule (stadium), the fourth shape: its geometry against independent constructions, and
both planners, the CLI commands and the plots on it (examples/capsule.toml).

References are built without the shape's own code: the boundary as "distance r from the core
segment" (closest point on a segment), the support point by brute force over a dense outline,
area and inertia by integration over a grid."""

import math

import casadi as ca
import numpy as np
import pytest

from bat_opt import load_problem, solve
from bat_opt.model.backend import rotate
from bat_opt.model.constants import TARGET_TOL
from bat_opt.model.shapes import SHAPES, Capsule
from bat_opt.problem import ProblemError, problem_from_dict

from conftest import EXAMPLES, assert_png_drawn

H, R = 0.05, 0.025
CAP = Capsule(H, R)
ANGLES = np.array([0.0, 0.3, 1.2, 2.9, -2.0, math.pi / 2])


def core_closest(px, py, h=H):
    """The closest point of the core segment [-h, h] x {0} to (px, py)."""
    return np.clip(px, -h, h), np.zeros_like(py)


def test_registered_under_its_kind():
    assert SHAPES["capsule"] is Capsule


def test_contacts_lie_on_the_boundary_with_inward_normals():
    """Catches: a cap centre on the wrong side (the point would be 2h off the boundary), an
    outward normal, a missing rotation to the world frame."""
    rx, ry, nx, ny, s = CAP.contacts(ANGLES, 64)
    assert np.all(nx > 0)
    bx, by = rotate(-ANGLES[:, None], rx, ry)           # back to the body frame
    nbx, nby = rotate(-ANGLES[:, None], nx, ny)
    cx, cy = core_closest(bx, by)
    dist = np.hypot(bx - cx, by - cy)
    assert np.allclose(dist, R, atol=1e-12)
    # the inward normal points from the boundary point to the core
    assert np.allclose(nbx, (cx - bx) / R, atol=1e-12) and np.allclose(nby, (cy - by) / R, atol=1e-12)


def test_support_is_the_extreme_point_of_the_discs_about_the_core():
    """The capsule is the union of the discs of radius R about the core's points, so its extreme
    value along u = -n is max over core points c of u.c, plus R (brute force over 20001 core
    points). Catches: support returning the point extreme along +n instead of -n, or a point
    off the boundary."""
    core = np.linspace(-H, H, 20_001)
    for phi in ANGLES:
        for psi in np.linspace(-1.5, 1.5, 7):
            nx, ny = math.cos(psi), math.sin(psi)
            sx, sy = CAP.support(phi, nx, ny)
            cx, cy = rotate(phi, core, 0.0 * core)
            assert -(nx * sx + ny * sy) == pytest.approx(np.max(-(nx * cx + ny * cy)) + R, abs=1e-12)
            bx, by = rotate(-phi, sx, sy)
            qx, qy = core_closest(bx, by)
            assert math.hypot(bx - qx, by - qy) == pytest.approx(R, abs=1e-12)


def test_area_perimeter_and_the_examples_inertia_by_integration():
    """Catches: a wrong area or perimeter (the drag model reads them) and a wrong inertia
    in examples/capsule.toml (3.22e-5 kg m^2, its three printed digits)."""
    n = 2001
    xs = np.linspace(-(H + R), H + R, n)
    ys = np.linspace(-R, R, n)
    X, Y = np.meshgrid(xs, ys)
    cx, _ = core_closest(X, Y)
    inside = np.hypot(X - cx, Y) <= R
    cell = (xs[1] - xs[0]) * (ys[1] - ys[0])
    area = inside.sum() * cell
    assert area == pytest.approx(CAP.area, rel=2e-3)
    P = load_problem(EXAMPLES / "capsule.toml")
    inertia = P.object.mass / area * np.sum((X**2 + Y**2)[inside]) * cell
    assert P.object.inertia == pytest.approx(inertia, rel=5e-3)
    xy = CAP.outline(100_000)
    assert CAP.perimeter == pytest.approx(np.sum(np.hypot(*np.diff(xy, axis=0).T)), rel=1e-8)
    shoelace = 0.5 * abs(np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]))
    assert CAP.area == pytest.approx(shoelace, rel=1e-8)


def test_the_nlp_parametrisation_reproduces_the_sampled_contacts_on_both_backends():
    """Catches: a cap chosen by the wrong group, s bounds that exclude the start, and a CasADi
    expression that differs from the numpy one."""
    rx, ry, nx, ny, s = CAP.contacts(np.array([0.7]), 40)
    S = ca.SX.sym("s")
    P1, P2 = ca.SX.sym("p1"), ca.SX.sym("p2")
    f = ca.Function("c", [S, P1, P2], list(Capsule.nlp_contact(S, P1, P2)))
    for k in range(40):
        (p1, p2), (lo, hi), s0 = CAP.nlp_choice(float(s[0, k]))
        assert lo <= s0 <= hi
        gx, gy, nbx, nby = Capsule.nlp_contact(s0, p1, p2)
        assert np.allclose(rotate(0.7, gx, gy), (rx[0, k], ry[0, k]), atol=1e-14)
        assert np.allclose(rotate(0.7, nbx, nby), (nx[0, k], ny[0, k]), atol=1e-14)
        assert np.allclose([float(v) for v in f(s0, p1, p2)], [gx, gy, nbx, nby], atol=1e-15)


@pytest.mark.parametrize("planner", ["discretised", "nlp", "nlp-free-time"])
def test_every_planner_plans_the_capsule_example(planner):
    """The plan re-simulates to the target, and its contact lies on the capsule's boundary
    (checked from the flight and the core segment, not from the planner's own contact)."""
    P = load_problem(EXAMPLES / "capsule.toml")
    plan = solve(P, planner)
    assert plan.ok, plan.reason
    assert plan.target_error < TARGET_TOL
    x, y, _, _, phi, _ = (float(v) for v in P.flight.at(plan.t_hit))
    bx, by = rotate(-phi, plan.contact_point[0] - x, plan.contact_point[1] - y)
    cx, cy = core_closest(bx, by)
    assert math.hypot(bx - cx, by - cy) == pytest.approx(R, abs=1e-6)


def test_the_nlp_is_not_worse_than_the_discretised_planner_on_the_capsule():
    P = load_problem(EXAMPLES / "capsule.toml")
    d = solve(P, "discretised")
    n = solve(P, "nlp", hit_time=d.t_hit)
    assert n.ok and n.energy <= d.energy + 1e-6


@pytest.mark.parametrize("change, key, words", [
    ({"half_length": None}, "object.half_length", "missing; required for shape = \"capsule\""),
    ({"semi_axes": [0.1, 0.05]}, "object.semi_axes", "not used by shape = \"capsule\""),
    ({"half_length": 0.0}, "object.half_length = 0.0", "must be > 0 m"),
    ({"radius": -0.01}, "object.radius = -0.01", "must be > 0 m"),
])
def test_problem_file_errors_name_the_capsule_key(change, key, words):
    obj = {"shape": "capsule", "half_length": H, "radius": R, "mass": 0.0175, "inertia": 3.22e-5}
    obj.update(change)
    obj = {k: v for k, v in obj.items() if v is not None}
    data = {"object": obj, "throw": {"position": [1.5, 0.7], "velocity": [-2.8, 1.2]}, "task": {"target": [1.5, 0.1]}}
    with pytest.raises(ProblemError) as e:
        problem_from_dict(data)
    assert str(e.value).startswith(key) and words in str(e.value)


def test_the_cli_commands_and_plots_work_on_the_capsule(run, tmp_path):
    ex = EXAMPLES / "capsule.toml"
    for argv in (["solve", ex, "--plot", tmp_path / "bat.png"],
                 ["poses", ex, "--time", "0.37", "--plot", tmp_path / "poses.png"],
                 ["export", ex, "--swing-model", "jerk-limited", "--out", tmp_path / "c.csv", "--plot", tmp_path / "cmd.png"],
                 ["compare", ex, "--plot", tmp_path / "region.png"],
                 ["simulate", ex, "--throws", "2", "--mode", "replan", "--plot", tmp_path / "sim.png"]):
        code, out, err = run(*argv)
        assert code == 0, (argv, err)
    for name in ("bat", "poses", "cmd", "region", "sim"):
        assert_png_drawn(tmp_path / f"{name}.png")   # a drawn image, not only a PNG header
