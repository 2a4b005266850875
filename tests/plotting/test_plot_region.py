"""plot_region (Fig. 6a): the feasible states (theta1, theta1_dot) at the paper's hit time 0.39 s.

The figure must agree with the planner: its grid of theta1_dot per pose tests (26), (31) and
Omega as bat_opt.planners.discretised does, so at every sampled pose the plotted feasible
theta1_dot are the planner's interval [eta_a, eta_b] to within one grid step, and the discretised
and NLP optima lie in the filled region.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text

from bat_opt import default_problem
from bat_opt.planners import discretised
from bat_opt.plan import Status
from bat_opt.plotting import plot_region
from bat_opt.plotting.region import _REGION_COLUMNS, _pose_runs, _region_grid
from bat_opt import solve

from conftest import assert_png_drawn

T_HIT = 0.39  # Sec. IV, Fig. 6
POINTS = 400


@pytest.fixture(scope="module")
def problem():
    return default_problem()


@pytest.fixture(scope="module")
def plans(problem):
    d = discretised.plan(problem, hit_time=T_HIT)
    n = solve(problem, "nlp", hit_time=T_HIT)
    assert d.ok and n.ok
    return d, n


@pytest.fixture(scope="module")
def fig(problem, plans):
    return plot_region(problem, T_HIT, plans, theta1_dot_points=POINTS)


@pytest.fixture(scope="module")
def states(problem):
    return discretised.evaluate(problem, [T_HIT])


def with_gid(ax, prefix):
    return [a for a in ax.get_children() if str(a.get_gid()).startswith(prefix)]


def legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_region_axes_and_artists(problem, fig, plans, states):
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert "theta_1" in ax.get_xlabel() and "[rad]" in ax.get_xlabel()
    assert "dot" in ax.get_ylabel() and "[rad/s]" in ax.get_ylabel()
    w1 = problem.arm.omega[0]
    lo, hi = ax.get_ylim()
    assert lo <= -w1 and hi >= w1 and hi - lo < 2.2 * w1
    title = ax.get_title()
    assert f"t = {T_HIT:.3f} s" in title and "impact model rigid" in title and "energy model rigid" in title
    assert problem.name in fig.get_suptitle()

    assert with_gid(ax, "region_")                        # the green fill
    # eta_c along the poses, in increasing theta1
    (eta,) = with_gid(ax, "eta_c")
    order = np.argsort(states.theta1)
    np.testing.assert_allclose(eta.get_xdata(), states.theta1[order])
    np.testing.assert_allclose(eta.get_ydata(), states.eta_c[order])
    # (31): the joint-1 timing curve |theta1_dot|/delta1 = 2 (tau_max - tau_p - r1) bounds the
    # region from above, and every bounding curve is labelled by its inequality
    solid = {a.get_gid() for a in with_gid(ax, "constraint_") if not a.get_gid().endswith("_ext")}
    assert "constraint_02" in solid and len(solid) >= 2
    labels = legend_texts(ax)
    assert sum(t.startswith("(31):") for t in labels) == len(solid)
    assert len(with_gid(ax, "omega2")) == 2 and with_gid(ax, "theta2_dot_zero")
    # the plans, at their states, with their energies
    for k, p in enumerate(plans):
        (m,) = with_gid(ax, f"plan_{k}")
        np.testing.assert_allclose([m.get_xdata()[0], m.get_ydata()[0]], [p.theta[0], p.theta_dot[0]])
        assert any(t.startswith(f"{p.planner}: E = {p.energy:.3f} J") for t in labels)
    assert len({m.get_marker() for k in range(2) for m in with_gid(ax, f"plan_{k}")}) == 2


def test_region_grid_is_the_planners_interval(problem, states):
    """At every sampled pose the grid's feasible theta1_dot are [eta_a, eta_b] (one interval)."""
    step = 2 * problem.arm.omega[0] / (POINTS - 1)
    seen = 0
    for _, run in _pose_runs(states):
        g = _region_grid(problem, states, run, T_HIT, POINTS)
        y = g["theta1_dot"]
        for c in np.flatnonzero(g["is_pose"]):
            k = run[np.searchsorted(states.theta1[run], g["theta1"][c])]
            ok = g["ok"][:, c]
            if not states.feasible[k]:
                assert not ok.any()
                continue
            seen += 1
            a, b = states.eta_a[k], states.eta_b[k]
            assert np.all((y[ok] >= a - 1e-12) & (y[ok] <= b + 1e-12))
            assert np.all(ok[(y > a + step) & (y < b - step)])
            assert ok[np.abs(y - states.theta1_dot[k]) <= step].any() or b - a < step
    assert seen == int(states.feasible.sum()) > 0


def test_region_holds_the_plans(fig, plans, problem, states):
    """The filled region holds the discretised optimum and the NLP's, to within a grid step.

    Both sit on its boundary: the NLP's at the corner where the joint-1 timing curve of (31)
    meets -Omega_1, so "within" is two steps of the grid in each direction.
    """
    ax = fig.axes[0]
    paths = [p for a in with_gid(ax, "region_") for p in a.get_paths()]
    step = 2 * problem.arm.omega[0] / (POINTS - 1)
    x_step = np.ptp(states.theta1) / _REGION_COLUMNS   # one run of poses here
    for p in plans:
        th1, th1d = p.theta[0], p.theta_dot[0]
        near = [(th1 + i * x_step, th1d + j * step) for i in range(-2, 3) for j in range(-2, 3)]
        assert any(path.contains_point(q) for path in paths for q in near), p.planner
    # and not a state well outside it
    assert not any(path.contains_point((plans[0].theta[0], 0.5)) for path in paths)


def test_region_infeasible_hit_time(problem, tmp_path):
    fig = plot_region(problem, 0.1, [discretised.plan(problem, hit_time=0.1)])
    ax = fig.axes[0]
    (msg,) = [t for t in ax.get_children() if isinstance(t, Text) and t.get_gid() == "message"]
    assert "no feasible poses" in msg.get_text() and "beyond the reach" in msg.get_text()
    assert not with_gid(ax, "region_") and not with_gid(ax, "constraint_")
    assert any(Status.OUT_OF_REACH.value in t for t in legend_texts(ax))
    fig.savefig(tmp_path / "bad.png")
    assert_png_drawn(tmp_path / "bad.png")


def test_region_poses_without_velocities(problem):
    """Poses exist at 0.39 s, but a 10 ms swing budget admits no theta1_dot."""
    late = problem.with_task(planning_latency=0.38)
    ax = plot_region(late, T_HIT).axes[0]
    (msg,) = [t for t in ax.get_children() if isinstance(t, Text) and t.get_gid() == "message"]
    assert "no theta1_dot satisfies" in msg.get_text()
    assert not with_gid(ax, "region_")


def test_region_saves_png(fig, tmp_path):
    """Bug caught: a figure that saves as an empty (or tiny) image."""
    out = tmp_path / "region.png"
    fig.savefig(out, dpi=80)
    assert_png_drawn(out)
